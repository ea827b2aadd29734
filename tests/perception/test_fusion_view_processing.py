from __future__ import annotations

import numpy as np
import pytest

from perception.config import ViewProcessingConfig
from perception.types import CLASS_IDS, Instance
from perception.view_processing import NO_INSTANCE, behind_edges, erode_labels, process_view, scene_pixels
from tests.fusion_helpers import K_SMALL as K
from tests.fusion_helpers import box, frame, instance

NO_EROSION = ViewProcessingConfig(erode_px=0, min_mask_area_px=1, behind_jump_m=0.0)


def test_overlapping_masks_of_one_class_merge_and_others_do_not() -> None:
    insts = [
        instance(K, (5, 15), (5, 15), "cane", 0.8, 1),
        instance(K, (8, 18), (5, 15), "cane", 0.9, 2),  # 70 % of the smaller one overlaps the first: merged
        instance(K, (14, 24), (14, 24), "cane", 0.7, 3),  # shares 4 of its 100 pixels with the union: kept apart
        instance(K, (5, 15), (5, 15), "node", 0.95, 4),  # same pixels, another class: never merged
    ]
    v = process_view(frame(0.3), insts, NO_EROSION)
    assert v.stats.masks_merged == 1
    canes = [i for i in v.instances if i.class_name == "cane"]
    assert sorted(len(i.source_ids) for i in canes) == [1, 2]
    merged = next(i for i in canes if len(i.source_ids) == 2)
    assert set(merged.source_ids) == {1, 2} and merged.score == pytest.approx(0.9)
    # The node's higher score wins the shared pixels; the merged cane keeps the rest of its union.
    assert merged.area_px == box(K, (5, 18), (5, 15)).sum() - 100
    assert any(i.class_name == "node" and i.area_px == 100 for i in v.instances)


def test_small_masks_are_dropped_and_masks_may_be_hidden() -> None:
    insts = [instance(K, (0, 3), (0, 3), "node", 0.9, 1), instance(K, (10, 30), (10, 30), "cane", 0.8, 2),
             instance(K, (12, 28), (12, 28), "arm", 0.95, 3)]
    v = process_view(frame(0.3), insts, ViewProcessingConfig(min_mask_area_px=20, erode_px=0))
    assert v.stats.masks_small == 1
    assert sorted(i.class_name for i in v.instances) == ["arm", "cane"]
    # Covered completely by a higher-scored mask, a mask has no pixel left and is reported hidden.
    hidden = process_view(frame(0.3), [instance(K, (12, 20), (12, 20), "cane", 0.5, 1),
                                        instance(K, (10, 30), (10, 30), "arm", 0.9, 2)], NO_EROSION)
    assert hidden.stats.masks_hidden == 1 and [i.class_name for i in hidden.instances] == ["arm"]


def test_erosion_peels_boundaries_between_labels_but_not_the_image_border() -> None:
    lab = np.full((10, 10), -1, np.int32)
    lab[2:8, 2:8] = 0
    lab[0:10, 8:10] = 1  # touches the border on three sides
    out = erode_labels(lab, 1)
    assert (out == 0).sum() == 4 * 4
    assert (out[:, 9] == 1).all()  # the image border does not erode
    assert (out[:, 8] == -1).all()  # but the boundary with label 0's neighbourhood does
    assert np.array_equal(erode_labels(lab, 0), lab)


def test_depth_is_kept_inside_masks_and_in_range() -> None:
    d = np.full((K.height, K.width), 0.3, np.float32)
    d[10, 10] = np.nan
    d[11, 10] = np.inf
    d[12, 10] = 0.0
    d[13, 10] = 0.05  # closer than the D405 sees
    d[14, 10] = 0.8  # farther
    v = process_view(frame(d), [instance(K, (10, 20), (10, 20))], NO_EROSION)
    assert v.stats.masked_px == 100
    assert v.stats.depth_missing_px == 3 and v.stats.depth_out_of_range_px == 2
    assert len(v) == 95 and np.all(v.depth_m == np.float32(0.3))
    inside = box(K, (10, 20), (10, 20)).reshape(-1)
    assert inside[v.pixels].all()
    assert np.all(v.class_id == CLASS_IDS["cane"]) and np.all(v.instance == 0) and np.all(v.score == np.float32(0.9))


def test_mask_pixels_behind_their_own_mask_are_dropped() -> None:
    # A cane 10 px wide at 0.30 m in front of a spur at 0.33 m; its mask drawn 2 px too wide on the left takes
    # the spur's depth there.
    d = np.full((K.height, K.width), 0.33, np.float32)
    d[5:35, 12:22] = 0.30
    d[20, 16] = 0.25  # a flying pixel in front of the cane: its neighbours stay
    mask = box(K, (5, 35), (10, 22))
    cfg = ViewProcessingConfig(erode_px=0, min_mask_area_px=1)
    v = process_view(frame(d), [Instance("cane", mask, 0.9, 1)], cfg)
    assert v.stats.behind_edge_px == 2 * 30  # the two spur columns, not the cane's own pixels
    assert len(v) == 10 * 30 and np.all(v.depth_m <= np.float32(0.30))
    # The cane's curved surface (a few mm deeper towards its outline) is its own: under the jump, kept.
    d2 = d.copy()
    d2[5:35, 12] = 0.305
    d2[5:35, 21] = 0.305
    assert process_view(frame(d2), [Instance("cane", mask, 0.9, 1)], cfg).stats.behind_edge_px == 60
    # Off (0), or another label behind: nothing dropped.
    assert process_view(frame(d), [Instance("cane", mask, 0.9, 1)], NO_EROSION).stats.behind_edge_px == 0
    lab = np.full((K.height, K.width), -1, np.int32)
    lab[5:35, 12:22] = 0
    lab[5:35, 10:12] = 1
    assert not behind_edges(lab, d, 0.01).any()


def reference_behind_edges(labels: np.ndarray, depth: np.ndarray, jump: float, wp: int, q: float) -> np.ndarray:
    """behind_edges pixel by pixel: the quantile read off each window's sorted same-label depths."""
    h, w = labels.shape
    d = np.where(np.isfinite(depth) & (depth > 0), depth, np.nan).astype(np.float32)
    out = np.zeros((h, w), bool)

    def edge(r: int, c: int) -> bool:
        return labels[r, c] >= 0 and any(0 <= r + a < h and 0 <= c + b < w and labels[r + a, c + b] == labels[r, c]
                                         and d[r, c] - d[r + a, c + b] > jump for a, b in ((-1, 0), (1, 0), (0, -1), (0, 1)))
    edges = {(r, c) for r in range(h) for c in range(w) if edge(r, c)}
    for r in range(h):
        for c in range(w):
            if labels[r, c] < 0 or not np.isfinite(d[r, c]):
                continue
            win = [(r + a, c + b) for a in range(-wp, wp + 1) for b in range(-wp, wp + 1)]
            if not any(p in edges for p in win):
                continue
            vals = sorted(float(d[p]) for p in win if 0 <= p[0] < h and 0 <= p[1] < w
                          and labels[p] == labels[r, c] and np.isfinite(d[p]))
            out[r, c] = d[r, c] - np.float32(vals[int(np.floor(q * (len(vals) - 1)))]) > jump
    return out


@pytest.mark.parametrize("seed", range(3))
def test_behind_edges_counts_the_nearer_neighbours_as_a_sorted_window_would(seed: int) -> None:
    rng = np.random.default_rng(seed)
    labels = rng.integers(-1, 3, (18, 23)).astype(np.int32)
    labels[4:14, 5:17] = 1  # one large mask among small ones that reach the image's border
    depth = rng.uniform(0.28, 0.36, labels.shape).astype(np.float32)  # depth edges (> 2 cm) inside every mask
    depth[rng.random(labels.shape) < 0.1] = np.nan  # no depth
    depth[:, :3] = 0.0
    for wp, q in ((1, 0.0), (2, 0.25), (3, 0.5), (2, 1.0)):
        assert np.array_equal(behind_edges(labels, depth, 0.02, wp, q), reference_behind_edges(labels, depth, 0.02, wp, q))


def test_no_masks_and_semantic_masks() -> None:
    empty = process_view(frame(0.3), [], ViewProcessingConfig())
    assert len(empty) == 0 and empty.instances == [] and empty.stats.masks_in == 0
    semantic = process_view(frame(0.3), [instance(K, (5, 25), (5, 25), "cordon", 0.9, -1)], NO_EROSION)
    assert len(semantic) == 400 and semantic.instances == []
    assert np.all(semantic.instance == NO_INSTANCE) and np.all(semantic.class_id == CLASS_IDS["cordon"])
    blank = process_view(frame(0.3), [Instance("cane", np.zeros((K.height, K.width), bool), 0.9, 1)], NO_EROSION)
    assert len(blank) == 0 and blank.stats.masks_small == 1


@pytest.mark.parametrize(
    ("inst", "message"),
    [
        (Instance("cane", np.zeros((4, 4), bool), 0.9, 1), "expected shape"),
        (Instance("cane", np.zeros((48, 64), np.uint8), 0.9, 1), "boolean mask"),
        (Instance("cane", np.zeros((48, 64), bool), 1.5, 1), "confidence in"),
    ],
)
def test_bad_instances_are_named(inst: Instance, message: str) -> None:
    with pytest.raises(ValueError, match=message) as e:
        process_view(frame(0.3), [inst], index=3)
    assert "view 3 instances[0]" in str(e.value)


def test_duplicate_ids_are_rejected() -> None:
    with pytest.raises(ValueError, match="duplicate instance id 7"):
        process_view(frame(0.3), [instance(K, (0, 5), (0, 5), id=7), instance(K, (9, 15), (9, 15), id=7)])


def test_scene_pixels_leave_out_depth_edges_and_invalid_depth() -> None:
    d = np.full((K.height, K.width), 0.40, np.float32)
    d[:, 32:] = 0.30  # a step of 10 cm between columns 31 and 32
    d[0, 0] = np.nan
    px, depth = scene_pixels(frame(d), ViewProcessingConfig(), edge_jump_m=0.01)
    cols = px % K.width
    assert not np.isin(cols, [31, 32]).any()
    assert 0 not in px and len(px) == K.height * (K.width - 2) - 3  # the NaN and the two pixels next to it
    assert set(np.unique(depth)) == {np.float32(0.3), np.float32(0.4)}
