from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from perception.backprojection import ATTRIBUTES, backproject, cloud_arrays, empty_cloud, make_cloud
from perception.config import ViewProcessingConfig
from perception.merging import select_by_score, voxel_keys
from perception.types import CLASS_IDS
from perception.view_processing import process_view
from tests.fusion_helpers import K_SMALL as K
from tests.fusion_helpers import frame, instance, rotation


def test_backprojection_follows_the_pixel_convention_and_the_pose() -> None:
    T = np.eye(4)
    T[:3, :3] = rotation([0.2, 1.0, 0.1], 30.0)
    T[:3, 3] = [0.1, -0.2, 0.5]
    d = np.full((K.height, K.width), 0.30, np.float32)
    view = process_view(frame(d, T=T), [instance(K, (0, K.height), (0, K.width), "arm", 0.8, 5)],
                        ViewProcessingConfig(erode_px=0), index=4)
    pcd = backproject(view)
    arr = cloud_arrays(pcd)
    assert set(ATTRIBUTES) <= set(arr) and len(arr["positions"]) == K.width * K.height
    for name, dtype in ATTRIBUTES.items():
        assert arr[name].dtype == dtype, name
    assert np.all(arr["view"] == 4) and np.all(arr["class"] == CLASS_IDS["arm"]) and np.all(arr["instance"] == 0)
    # Back in the camera frame every point has z = depth and projects onto the pixel it came from.
    p_cam = (arr["positions"].astype(float) - T[:3, 3]) @ T[:3, :3]
    assert np.allclose(p_cam[:, 2], 0.30, atol=1e-6)
    u = K.fx * p_cam[:, 0] / p_cam[:, 2] + K.cx
    v = K.fy * p_cam[:, 1] / p_cam[:, 2] + K.cy
    assert np.allclose(u, arr["pixel"] % K.width, atol=1e-3) and np.allclose(v, arr["pixel"] // K.width, atol=1e-3)
    # The pixels nearest the principal point lie next to the optical axis (within one pixel's footprint).
    centre = np.argmin(np.hypot(u - K.cx, v - K.cy))
    assert np.hypot(p_cam[centre, 0], p_cam[centre, 1]) < 0.30 / K.fx
    # Another pose moves the points rigidly.
    other = cloud_arrays(backproject(view, np.eye(4)))["positions"].astype(float)
    assert np.allclose(other @ T[:3, :3].T + T[:3, 3], arr["positions"], atol=1e-6)


def test_empty_views_give_empty_clouds_with_every_attribute() -> None:
    view = process_view(frame(0.3), [], ViewProcessingConfig())
    pcd = backproject(view)
    assert pcd.is_empty() and set(ATTRIBUTES) <= set(cloud_arrays(pcd))
    assert set(ATTRIBUTES) <= set(cloud_arrays(empty_cloud()))
    with pytest.raises(ValueError, match="attribute 'score'"):
        make_cloud(np.zeros((3, 3)), score=np.zeros(2))


def test_voxel_keys_group_points_by_voxel() -> None:
    p = np.array([[0.0001, 0.0001, 0.0001], [0.0024, 0.0024, 0.0024], [0.0026, 0.0, 0.0], [-0.0001, 0.0, 0.0]])
    k = voxel_keys(p, 0.0025)
    assert k[0] == k[1] and len(set(k.tolist())) == 3
    # Huge extents (beyond packed keys) take the slow path and group the same way.
    kf = voxel_keys(np.vstack([p, [[1e9, 1e9, 1e9]]]), 0.0025)
    assert kf[0] == kf[1] and len(set(kf.tolist())) == 4
    assert voxel_keys(np.zeros((0, 3)), 0.01).shape == (0,)


def test_selection_keeps_the_most_confident_point_of_each_voxel() -> None:
    p = np.array([[0.001, 0.001, 0.001], [0.002, 0.002, 0.002], [0.0011, 0.001, 0.001], [0.01, 0.0, 0.0]])
    score = np.array([0.7, 0.9, 0.9, 0.5], np.float32)
    assert select_by_score(p, score, 0.0025).tolist() == [1, 3]
    # On equal scores the lower tie-break (the earlier view) wins.
    assert select_by_score(p, score, 0.0025, tiebreak=np.array([0, 3, 1, 0])).tolist() == [2, 3]
    assert select_by_score(p, score, 0.0025, tiebreak=np.array([0, 300, 1, 0])).tolist() == [2, 3]  # slow path
    assert select_by_score(np.zeros((0, 3)), np.zeros(0), 0.01).shape == (0,)
    with pytest.raises(ValueError, match="finite scores"):
        select_by_score(p, np.array([0.1, np.nan, 0.2, 0.3]), 0.0025)


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 300), st.integers(0, 10_000), st.sampled_from([0.001, 0.0025, 0.01]))
def test_selection_is_one_point_per_voxel_with_the_maximum_score(n: int, seed: int, voxel: float) -> None:
    rng = np.random.default_rng(seed)
    p = rng.uniform(-0.02, 0.02, (n, 3))
    score = np.round(rng.uniform(0.7, 1.0, n), 2)  # rounded: ties happen
    keep = select_by_score(p, score, voxel)
    keys = voxel_keys(p, voxel)
    assert len(keep) == len(np.unique(keys)) and len(np.unique(keys[keep])) == len(keep)
    for i in keep:
        assert score[i] == score[keys == keys[i]].max()
