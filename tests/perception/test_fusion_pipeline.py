from __future__ import annotations

import json

import numpy as np
import pytest

from perception.config import FusionConfig
from perception.fusion import VineCloud, fuse_views
from perception.types import CLASS_IDS
from tests.fusion_helpers import K_SMALL as K
from tests.fusion_helpers import frame, instance


def _assert_clear(result, points: int | None = None) -> None:
    """A result that is well formed whatever the input: consistent arrays, JSON-ready summary."""
    c = result.cloud
    n = len(c)
    assert c.points.shape == (n, 3) and all(len(a) == n for a in (c.class_id, c.score, c.instance, c.view, c.pixel))
    if points is not None:
        assert n == points
    assert set(np.unique(c.instance)) <= set(range(len(result.instances))) | {-1}
    assert sum(i.points for i in result.instances) == int(np.count_nonzero(c.instance >= 0))
    json.dumps(result.to_json())


def test_no_views() -> None:
    r = fuse_views([], [])
    _assert_clear(r, 0)
    assert r.instances == [] and r.registration.accepted == [] and "no views" in r.warnings


def test_views_without_masks_give_an_empty_cloud_but_a_registration() -> None:
    r = fuse_views([frame(0.3), frame(0.3)], [[], []])
    _assert_clear(r, 0)
    assert r.registration.accepted == [0, 1] and r.instances == []
    # what the segmenter missed is still a surface the views saw: the planning scene gets it
    assert len(r.scene_points) > 0 and np.allclose(r.scene_points[:, 2], 0.3, atol=0.01)


def test_nan_depth_everywhere_is_no_view_at_all() -> None:
    r = fuse_views([frame(np.nan), frame(np.nan)], [[instance(K, (0, 20), (0, 20))], []])
    _assert_clear(r, 0)
    assert r.views[0].depth_missing_px > 0 and r.registration.accepted == []
    assert any("no view was accepted" in w and "no_points" in w for w in r.warnings)


def test_one_view() -> None:
    insts = [instance(K, (2, 20), (2, 30), "cordon", 0.9, 11), instance(K, (24, 44), (30, 36), "cane", 0.8, 12),
             instance(K, (30, 36), (40, 46), "node", 0.95, 13)]
    cfg = FusionConfig()
    cfg.view.erode_px = 0
    r = fuse_views([frame(0.3)], [insts], cfg)
    _assert_clear(r)
    assert r.registration.accepted == [0] and not r.registration.loop_closed
    assert sorted(i.class_name for i in r.instances) == ["cane", "cordon", "node"]
    node = r.instances_of("node")[0]
    assert node.sources == ((0, 2),) and node.views == (0,) and not node.from_clustering
    # One point per voxel: the cloud is the view's points at the voxel's resolution, none lost across classes.
    assert 0 < len(r.cloud) <= 18 * 28 + 20 * 6 + 36
    assert set(np.unique(r.cloud.class_id)) == {CLASS_IDS[c] for c in ("cordon", "cane", "node")}


def test_every_view_rejected_is_reported() -> None:
    cfg = FusionConfig()
    cfg.registration.min_points = 10**6
    r = fuse_views([frame(0.3), frame(0.3)], [[instance(K, (0, 20), (0, 20))]] * 2, cfg)
    _assert_clear(r, 0)
    assert [v.reason for v in r.registration.views] == ["too_few_points"] * 2
    assert any("too_few_points" in w for w in r.warnings)


def test_masked_registration_without_masks_does_not_crash() -> None:
    cfg = FusionConfig()
    cfg.registration.points = "masked"
    r = fuse_views([frame(0.3), frame(0.3)], [[], []], cfg)
    _assert_clear(r, 0)
    assert [v.reason for v in r.registration.views] == ["no_points", "no_points"]


def test_misuse_is_an_error() -> None:
    with pytest.raises(ValueError, match="2 frames but 1 instance lists"):
        fuse_views([frame(0.3), frame(0.3)], [[]])
    with pytest.raises(ValueError, match="not an RGBDFrame"):
        fuse_views([np.zeros((48, 64))], [[]])  # type: ignore[list-item]


def test_min_instance_views_drops_instances_seen_once() -> None:
    cfg = FusionConfig()
    cfg.view.erode_px = 0
    cfg.clustering.min_instance_views = 2
    both = instance(K, (2, 20), (2, 30), "cordon", 0.9, 1)
    r = fuse_views([frame(0.3), frame(0.3)], [[both, instance(K, (30, 40), (40, 50), "node", 0.9, 2)], [both]], cfg)
    _assert_clear(r)
    assert [i.class_name for i in r.instances] == ["cordon"] and r.unassigned_points > 0
    assert np.all(r.cloud.instance[r.cloud.class_id == CLASS_IDS["node"]] == -1)


def test_vine_cloud_converts_to_an_attributed_tensor_cloud() -> None:
    c = VineCloud(np.random.default_rng(0).normal(size=(5, 3)), np.full(5, 4, np.uint8), np.full(5, 0.9, np.float32),
                  np.arange(5, dtype=np.int32), np.zeros(5, np.int32), np.arange(5, dtype=np.int32))
    t = c.to_open3d()
    assert t.point["instance"].numpy().tolist() == [0, 1, 2, 3, 4] and t.point["class"].numpy().dtype == np.uint8
    assert c.of_class("cane").all() and len(VineCloud.empty()) == 0
