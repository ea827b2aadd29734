from __future__ import annotations

import numpy as np

from perception.clustering import UNASSIGNED, associate_instances, cluster_unassigned
from perception.config import FusionConfig
from perception.types import CLASS_IDS
from tests.fusion_helpers import cylinder


def _sphere(rng: np.random.Generator, c: np.ndarray, r: float, n: int) -> np.ndarray:
    d = rng.normal(size=(n, 3))
    return np.asarray(c) + r * d / np.linalg.norm(d, axis=1, keepdims=True)


def _stack(parts: list[tuple[int, int, str, np.ndarray]]):
    """(view, per-view instance, class, points) -> positions, class, view, instance arrays."""
    pos = np.vstack([p for *_, p in parts])
    cls = np.concatenate([np.full(len(p), CLASS_IDS[c], np.uint8) for _, _, c, p in parts])
    view = np.concatenate([np.full(len(p), v, np.int32) for v, _, _, p in parts])
    inst = np.concatenate([np.full(len(p), i, np.int32) for _, i, _, p in parts])
    return pos, cls, view, inst


def _noisy(rng: np.random.Generator, p: np.ndarray, keep: float = 0.8) -> np.ndarray:
    p = p[rng.uniform(size=len(p)) < keep]
    return p + rng.normal(0, 0.001, p.shape)


def test_touching_canes_of_two_regions_stay_apart_and_ids_are_matched_across_views() -> None:
    rng = np.random.default_rng(0)
    a = cylinder(rng, [0.0, 0.0, 0.0], [0.0, 0.0, 0.25], 0.004, 3000)
    b = cylinder(rng, [-0.12, 0.008, 0.0], [0.12, 0.008, 0.25], 0.004, 3000)  # crosses a, touching it
    parts = []
    for v in range(4):
        ids = rng.permutation([3, 8])  # the segmenter numbers them anew in each frame
        parts += [(v, int(ids[0]), "cane", _noisy(rng, a)), (v, int(ids[1]), "cane", _noisy(rng, b))]
    pos, cls, view, inst = _stack(parts)
    assoc = associate_instances(pos, cls, view, inst, [0, 1, 2, 3], FusionConfig())
    assert len(assoc.members) == 2 and assoc.merges == 0
    g = assoc.lookup(view, inst)
    for k, (v, i, _, _) in enumerate(parts):
        assert assoc.global_of[(v, i)] == assoc.global_of[parts[k % 2][:2]]  # same organ, same global
    # The points of each organ all carry one global id.
    n_a = [len(p) for *_, p in parts]
    starts = np.concatenate([[0], np.cumsum(n_a)])
    ids_a = {int(g[starts[k]]) for k in range(0, 8, 2)}
    ids_b = {int(g[starts[k]]) for k in range(1, 8, 2)}
    assert len(ids_a) == len(ids_b) == 1 and ids_a != ids_b


def test_close_nodes_are_not_merged_and_classes_are_kept_apart() -> None:
    rng = np.random.default_rng(1)
    n1, n2 = _sphere(rng, [0, 0, 0.10], 0.006, 400), _sphere(rng, [0, 0, 0.14], 0.006, 400)  # 4 cm apart
    cane = cylinder(rng, [0, 0, 0], [0, 0, 0.3], 0.0045, 3000)
    parts = []
    for v in range(3):
        parts += [(v, 0, "node", _noisy(rng, n1)), (v, 1, "node", _noisy(rng, n2)), (v, 2, "cane", _noisy(rng, cane))]
    parts.append((3, 0, "arm", _noisy(rng, cane)))  # one view calls the cane an arm: not merged into the cane
    pos, cls, view, inst = _stack(parts)
    assoc = associate_instances(pos, cls, view, inst, [0, 1, 2, 3], FusionConfig())
    classes = sorted(assoc.class_of.values())
    assert classes == sorted([CLASS_IDS["node"], CLASS_IDS["node"], CLASS_IDS["cane"], CLASS_IDS["arm"]])
    assert assoc.global_of[(0, 0)] == assoc.global_of[(2, 0)] != assoc.global_of[(0, 1)]


def test_partial_views_join_the_whole_organ_and_bridge_its_pieces() -> None:
    rng = np.random.default_rng(2)
    cane = cylinder(rng, [0, 0, 0], [0.02, 0, 0.3], 0.005, 4000)
    z = cane[:, 2]
    low, high = cane[z < 0.09], cane[z > 0.21]
    parts = [(0, 0, "cane", _noisy(rng, low)), (1, 0, "cane", _noisy(rng, high)), (2, 5, "cane", _noisy(rng, cane)),
             (3, 1, "cane", _noisy(rng, cane[(z > 0.1) & (z < 0.2)]))]
    pos, cls, view, inst = _stack(parts)
    assoc = associate_instances(pos, cls, view, inst, [0, 1, 2, 3], FusionConfig())
    assert len(assoc.members) == 1 and assoc.merges == 1
    assert sorted(assoc.members[0]) == [(0, 0), (1, 0), (2, 5), (3, 1)]


def test_small_instances_and_points_without_instances_are_left_out_of_association() -> None:
    rng = np.random.default_rng(3)
    cfg = FusionConfig()
    big = cylinder(rng, [0, 0, 0], [0, 0, 0.2], 0.005, 2000)
    tiny = _sphere(rng, [0.1, 0, 0], 0.002, cfg.clustering.min_instance_points - 1)
    pos, cls, view, inst = _stack([(0, 0, "cane", big), (0, 1, "node", tiny), (0, -1, "spur", big + [0.05, 0, 0])])
    assoc = associate_instances(pos, cls, view, inst, [0], cfg)
    assert list(assoc.global_of) == [(0, 0)]
    g = assoc.lookup(view, inst)
    assert np.all(g[: len(big)] == 0) and np.all(g[len(big):] == UNASSIGNED)
    empty = associate_instances(pos[:0], cls[:0], view[:0], inst[:0], [], cfg)
    assert empty.global_of == {} and len(empty.lookup(view, inst)) == len(view)


def test_dbscan_fallback_joins_touching_clusters_makes_new_ones_and_leaves_specks() -> None:
    rng = np.random.default_rng(4)
    cfg = FusionConfig()
    owned = cylinder(rng, [0, 0, 0], [0, 0, 0.1], 0.005, 800)
    touching = cylinder(rng, [0, 0, 0.1], [0, 0, 0.15], 0.005, 300)  # continues the instance
    isolated = cylinder(rng, [0.1, 0, 0], [0.1, 0, 0.1], 0.005, 800)  # another organ, no instance evidence
    speck = _sphere(rng, [0.3, 0.3, 0.3], 0.001, 3)  # below min_cluster_points
    other_class = cylinder(rng, [0, 0, 0.1], [0, 0, 0.15], 0.005, 300)  # touching but of another class
    pos = np.vstack([owned, touching, isolated, speck, other_class])
    cls = np.concatenate([np.full(800 + 300 + 800 + 3, CLASS_IDS["cane"]), np.full(300, CLASS_IDS["spur"])])
    inst = np.concatenate([np.zeros(800, int), np.full(300 + 800 + 3 + 300, UNASSIGNED)])
    out, made, left = cluster_unassigned(pos, cls, inst, next_id=1, cfg=cfg)
    assert np.all(out[800:1100] == 0)  # joined the instance it touches
    assert len(np.unique(out[1100:1900])) == 1 and out[1100] >= 1  # one new instance
    assert np.all(out[1900:1903] == UNASSIGNED)  # specks stay unassigned
    assert len(np.unique(out[1903:])) == 1 and out[1903] >= 1  # the spur is not absorbed by the cane ...
    assert {int(out[1100]), int(out[1903])} == {1, 2}  # ... and makes its own instance
    assert made == 2 and left == 3


def test_nodes_closer_than_the_association_grid_stay_apart_once_a_view_told_them_apart() -> None:
    rng = np.random.default_rng(5)
    cfg = FusionConfig()
    assert cfg.m(cfg.clustering.association_voxels) > 0.008  # the two nodes share grid cells
    n1, n2 = _sphere(rng, [0, 0, 0.1], 0.005, 500), _sphere(rng, [0.008, 0, 0.1], 0.005, 500)
    parts = [(0, 4, "node", _noisy(rng, n1)), (0, 9, "node", _noisy(rng, n2)), (1, 2, "node", _noisy(rng, n1)),
             (2, 7, "node", _noisy(rng, n2)), (3, 1, "node", _noisy(rng, n2)), (3, 3, "node", _noisy(rng, n1))]
    pos, cls, view, inst = _stack(parts)
    assoc = associate_instances(pos, cls, view, inst, [0, 1, 2, 3], cfg)
    assert len(assoc.members) == 2 and assoc.merges == 0
    g = assoc.global_of
    assert g[(0, 4)] == g[(1, 2)] == g[(3, 3)] != g[(0, 9)] == g[(2, 7)] == g[(3, 1)]
