"""End to end on the simulated vine: scan a region, segment with the thesis-level oracle, fuse, score."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bench.fusion import bench_fusion, scan_region, score_region
from perception.config import FusionConfig
from perception.fusion import fuse_views
from sim_hw.config import CameraConfig, SimConfig
from sim_hw.fake_camera import intrinsics_from_config
from sim_hw.oracle_segmenter import OracleSegmenter
from sim_hw.procedural import generate_vine
from sim_hw.renderer import VineRenderer
from sim_hw.scan_views import square_scan_angles, square_scan_views
from sim_hw.sim import truth_params
from sim_hw.world import base_transform

LOW_RES = SimConfig(camera=CameraConfig(width=424, height=240))


@pytest.fixture(scope="module")
def scanned():
    vine = generate_vine(LOW_RES.procedural, 0)
    region = vine.region_truth(truth_params(LOW_RES))[2]
    scan = scan_region(vine, VineRenderer(vine), region, base_transform(LOW_RES.base), intrinsics_from_config(LOW_RES.camera),
                       LOW_RES, OracleSegmenter("thesis", seed=0), np.random.default_rng(0))
    cfg = FusionConfig()
    result = fuse_views(scan.frames, scan.instances, cfg)
    single = [fuse_views([f], [i], cfg) for f, i in zip(scan.frames, scan.instances, strict=True)]
    return scan, result, score_region(scan, result, single)


def test_the_fused_cloud_sees_nodes_no_single_view_sees(scanned) -> None:
    _, _, score = scanned
    assert score.nodes_visible >= 5
    single = np.mean(score.nodes_single) / score.nodes_visible
    fused = score.nodes_fused / score.nodes_visible
    assert fused >= 0.95 and fused >= single + 0.15, (fused, single)


def test_injected_pose_errors_are_corrected(scanned) -> None:
    scan, result, score = scanned
    before = np.mean([e[0] for e in score.pose_before])
    after = np.mean([e[0] for e in score.pose_after])
    assert len(score.pose_after) >= 10 and result.registration.loop_closed
    assert after < 0.5 * before and after < 3.0, (before, after)
    assert np.mean(score.pose_relative) < 1000.0 * FusionConfig().voxel_size_m  # views agree to within a voxel


def test_labels_and_instances_match_the_truth(scanned) -> None:
    _, result, score = scanned
    assert score.class_correct / score.points > 0.95
    assert np.mean(score.purity) > 0.9 and np.mean(score.completeness) > 0.85
    assert len(result.instances_of("cordon")) == 1  # one cordon however many views saw it
    json.dumps(result.to_json())


def test_scan_views_follow_the_square_pattern() -> None:
    angles = square_scan_angles(12, 10.0, 5.0)
    assert angles.shape == (12, 2) and np.allclose(angles[0], [-10, 5])
    assert np.isclose(np.abs(angles[:, 0]).max(), 10) and np.isclose(np.abs(angles[:, 1]).max(), 5)
    target = np.array([0.1, 0.0, 1.0])
    views = square_scan_views(target, 0.3)
    for T in views:
        assert np.linalg.norm(T[:3, 3] - target) == pytest.approx(0.3)
        assert np.allclose(T[:3, 2], (target - T[:3, 3]) / 0.3)  # looking at the target
        assert T[1, 3] < 0  # from the robot's side of the row
    assert views[0][2, 3] > target[2] and views[0][0, 3] > target[0]  # first corner: looking down and to the left
    with pytest.raises(ValueError, match="n_views"):
        square_scan_angles(0)


def test_bench_reports_every_figure() -> None:
    out = bench_fusion(regions=1, seed=1, sim=LOW_RES)
    for key in ("fuse_s_median", "point_class_accuracy", "instance_purity", "instance_completeness",
                "node_recall_single_view", "node_recall_fused", "pose_error_mm_after", "pairwise_speedup",
                "pairwise_pose_error_mm"):
        assert out[key] is not None, key
    for key in ("point_class_accuracy", "instance_purity", "instance_completeness", "node_recall_fused"):
        assert 0.0 <= out[key] <= 1.0
    assert out["pairwise_speedup"] > 1.0 and out["regions"] == 1
    json.dumps(out)
    with pytest.raises(ValueError, match="regions"):
        bench_fusion(regions=0)
