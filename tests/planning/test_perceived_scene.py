"""The mission's planning scene: perceived voxels by layer, their centroids, replacement and removal."""

from __future__ import annotations

import numpy as np
import pytest

from planning.collision import CollisionWorld
from planning.robot_model import RobotModel
from planning.scene import DepthView, PerceivedScene, in_view, observing_seen_past, seen_past, seen_through


def _scene(robot: RobotModel) -> PerceivedScene:
    return PerceivedScene(lambda: CollisionWorld(robot), voxel_m=0.006)


def _rod(x: float, z0: float, z1: float, n: int = 400, rng: np.random.Generator | None = None) -> np.ndarray:
    """Points on a vertical rod of 5 mm radius at (x, 0.1), from z0 to z1."""
    rng = rng or np.random.default_rng(0)
    a = rng.uniform(0, 2 * np.pi, n)
    z = rng.uniform(z0, z1, n)
    return np.column_stack([x + 0.005 * np.cos(a), 0.1 + 0.005 * np.sin(a), z])


def test_voxels_keep_the_centroid_of_their_points_and_need_enough_of_them(robot: RobotModel) -> None:
    s = _scene(robot)
    dense = np.array([[0.4011, 0.1012, 0.5013]] * 3)  # three returns in one voxel
    stray = np.array([[0.30, -0.20, 0.40]])  # a single flying pixel
    assert s.add_points(np.vstack([dense, stray]), "detect") == 1
    assert np.allclose(s.points, dense[:1])  # the centroid, not the voxel's centre
    with pytest.raises(ValueError, match="layer"):
        s.add_points(dense, "lidar")


def test_fused_cloud_replaces_the_detect_voxels_around_its_region(robot: RobotModel) -> None:
    s = _scene(robot)
    s.add_points(_rod(0.40, 0.40, 0.60), "detect")
    s.add_points(_rod(0.40, 0.40, 0.60) + [0.0, 0.5, 0.0], "detect")  # another region, far along the row
    far_before = np.sum(s.points[:, 1] > 0.4)
    fused = _rod(0.41, 0.40, 0.60, rng=np.random.default_rng(1))
    s.add_fused(fused, center=np.array([0.40, 0.1, 0.5]), radius_m=0.15)
    pts = s.points
    near = pts[pts[:, 1] < 0.4]
    assert np.all(np.abs(np.hypot(near[:, 0] - 0.41, near[:, 1] - 0.1)) < 0.0065)  # only the fused rod is left
    assert np.sum(pts[:, 1] > 0.4) == far_before


def test_the_part_above_a_cut_leaves_the_scene_and_the_world(robot: RobotModel) -> None:
    s = _scene(robot)
    s.add_points(_rod(0.40, 0.40, 0.70), "fused")
    w0 = s.world()
    n0 = w0.vine_sphere_count
    dropped = s.clear_cut_part(np.array([0.40, 0.1, 0.55]), np.array([0.0, 0.0, 1.0]))
    assert dropped > 0 and s.points[:, 2].max() < 0.555
    w1 = s.world()
    assert w1 is not w0 and w1.vine_sphere_count == n0 - dropped
    assert s.world() is w1  # cached until the scene changes


def test_what_a_cut_removed_leaves_every_layer_and_the_rest_stays(robot: RobotModel) -> None:
    s = _scene(robot)
    s.add_points(_rod(0.40, 0.40, 0.70), "fused")
    s.add_points(_rod(0.40, 0.40, 0.70) + [0.0, 0.05, 0.0], "detect")  # a neighbour 5 cm away: stays
    n0 = len(s.points)
    gone = _rod(0.40, 0.55, 0.70, n=200, rng=np.random.default_rng(3))  # the model of the removed top
    dropped = s.clear_near(gone, radius_m=0.006)
    assert dropped > 0 and len(s.points) == n0 - dropped
    pts = s.points
    rod = pts[pts[:, 1] < 0.125]
    assert rod[:, 2].max() < 0.55 and rod[:, 2].min() < 0.41  # the kept part below stays
    assert np.sum(pts[:, 1] > 0.125) == np.sum(s.layer_points("detect")[:, 1] > 0.125) > 0
    assert s.clear_near(np.zeros((0, 3))) == 0
    with pytest.raises(ValueError, match="radius_m"):
        s.clear_near(gone, radius_m=0.0)


def test_forget_cut_keeps_the_stump_below_where_the_blades_closed(robot: RobotModel) -> None:
    # the rules put the cut at z 0.50 and modelled what it removes from 0.506 up; the plan slid it up to 0.52
    s = _scene(robot)
    s.add_points(_rod(0.40, 0.40, 0.70), "fused")
    removes = _rod(0.40, 0.506, 0.70, n=300, rng=np.random.default_rng(4))
    dropped = s.forget_cut(np.array([0.40, 0.1, 0.52]), np.array([0.0, 0.0, 1.0]), removes)
    assert dropped > 0
    z = s.points[:, 2]
    assert z.max() < 0.53 and np.sum((z > 0.505) & (z < 0.52)) > 0  # the stump from 0.50 to 0.52 stays
    assert s.forget_cut(np.array([0.40, 0.1, 0.45]), np.array([0.0, 0.0, 1.0])) > 0  # no model: the part above


def test_a_scan_replaces_only_the_detect_depth_it_saw(robot: RobotModel) -> None:
    # two detect rods near the region; the scan saw one of them (its fused points lie on it), not the other
    # (outside its view, 15 cm along y): that one stays an obstacle
    s = _scene(robot)
    seen, unseen = _rod(0.40, 0.40, 0.60), _rod(0.40, 0.40, 0.60) + [0.0, 0.15, 0.0]
    s.add_points(np.vstack([seen, unseen]), "detect")
    unseen_before = int(np.sum(s.points[:, 1] > 0.2))
    fused = _rod(0.405, 0.40, 0.60, rng=np.random.default_rng(1))
    centre = np.array([0.40, 0.17, 0.5])
    s.add_fused(fused, center=centre, radius_m=0.25, covers_m=0.03)
    pts = s.points
    assert unseen_before > 20 and int(np.sum(pts[:, 1] > 0.2)) == unseen_before
    on_seen = pts[pts[:, 1] < 0.2]
    assert np.all(np.abs(on_seen[:, 0] - 0.405) < 0.0065)  # only the fused rod where the scan looked
    # without covers_m the whole radius is replaced, the unseen rod with it
    s2 = _scene(robot)
    s2.add_points(np.vstack([seen, unseen]), "detect")
    s2.add_fused(fused, center=centre, radius_m=0.25)
    assert not np.any(s2.points[:, 1] > 0.2)


def _view(depth: np.ndarray) -> DepthView:
    """A 40 x 40 px camera at the origin of base_link looking along +z (x right, y down)."""
    return DepthView(depth, 40.0, 40.0, 20.0, 20.0, np.eye(4))


def test_seen_through_counts_the_views_that_looked_past_a_point_and_not_behind_a_surface() -> None:
    depth = np.zeros((40, 40))
    depth[:, :20] = 0.30  # a wall at 30 cm on the image's left half, no return on the right half
    pts = np.array([
        [-0.05, 0.0, 0.20],  # in front of the wall: seen empty
        [-0.05, 0.0, 0.295],  # on the wall's surface (within the margin): seen, the wall's own depth
        [-0.05, 0.0, 0.40],  # behind the wall: hidden
        [0.05, 0.0, 0.30],  # in the right half, nothing returned: seen empty
        [0.05, 0.0, 0.60],  # beyond the depth range: not seen
        [0.50, 0.0, 0.30],  # outside the image
    ])
    n = seen_through(pts, [_view(depth), _view(depth)], 0.07, 0.5, 0.01)
    assert n.tolist() == [2, 2, 0, 2, 0, 0]
    assert in_view(pts, [_view(depth)] * 2, 0.07, 0.5).tolist() == [2, 2, 2, 2, 0, 0]  # hidden or not, in the image
    assert seen_through(pts, [], 0.07, 0.5, 0.01).tolist() == [0] * 6


def test_a_scan_replaces_the_detect_depth_its_views_looked_through_and_keeps_what_lay_behind(robot: RobotModel) -> None:
    s = _scene(robot)
    depth = np.zeros((40, 40))
    depth[:, :20] = 0.30
    stray = np.repeat([[0.05, 0.0, 0.25]], 3, axis=0)  # detect noise where the scan saw nothing
    hidden = np.repeat([[-0.05, 0.0, 0.40]], 3, axis=0)  # behind the wall the scan saw: it may be there
    s.add_points(np.vstack([stray, hidden]), "detect")
    wall = np.repeat([[-0.05, 0.0, 0.30]], 3, axis=0)
    # one view is not enough to drop what the detect frames saw (a depth camera drops pixels now and then)
    s.add_fused(wall, np.zeros(3), 1.0, covers_m=0.01, views=[_view(depth)], seen_views=2)
    assert len(s.layer_points("detect")) == 2
    s.add_fused(wall, np.zeros(3), 1.0, covers_m=0.01, views=[_view(depth)] * 2, seen_views=2)
    assert np.allclose(s.layer_points("detect"), hidden[:1])
    # without views only the detect depth near the scan's surfaces goes, as before
    s2 = _scene(robot)
    s2.add_points(np.vstack([stray, hidden]), "detect")
    s2.add_fused(wall, np.zeros(3), 1.0, covers_m=0.01)
    assert len(s2.layer_points("detect")) == 2


def test_detect_depth_next_to_where_the_scan_view_ended_stays(robot: RobotModel) -> None:
    # a rod at 30 cm across the view, longer than the image (which ends at x = 0.15 there): the scan's cloud stops at
    # the image's edge; the detect depth beyond it, within covers_m of the cloud, is all there is of the rod's end
    s = _scene(robot)
    x = np.linspace(-0.10, 0.19, 300)
    rod = np.column_stack([x, np.zeros_like(x), np.full_like(x, 0.30)])
    s.add_points(np.repeat(rod, 3, axis=0), "detect")
    depth = np.zeros((40, 40))
    depth[19:21, :] = 0.30
    fused = np.repeat(rod[rod[:, 0] < 0.148], 3, axis=0)
    s.add_fused(fused, np.zeros(3), 1.0, covers_m=0.03, views=[_view(depth)] * 2, seen_views=2)
    left = s.layer_points("detect")
    assert len(left) and left[:, 0].min() > 0.149  # what the view had in its image went, the rod's end stayed
    assert left[:, 0].max() > 0.18
    # without views the rod's end within covers_m of the cloud goes with the rest, as before
    s2 = _scene(robot)
    s2.add_points(np.repeat(rod, 3, axis=0), "detect")
    s2.add_fused(fused, np.zeros(3), 1.0, covers_m=0.03)
    assert s2.layer_points("detect")[:, 0].min() > 0.17


def test_seen_past_counts_the_views_whose_depth_lies_beyond_a_point() -> None:
    depth = np.zeros((40, 40))
    depth[:, :20] = 0.30
    pts = np.array([
        [-0.05, 0.0, 0.20],  # a stray point in front of the wall: the views see past it
        [-0.05, 0.0, 0.298],  # on the wall: a surface they saw
        [-0.05, 0.0, 0.40],  # behind the wall: hidden, not seen past
        [0.05, 0.0, 0.30],  # where nothing returned: seen past
        [0.05, 0.0, 0.60],  # beyond the depth range
    ])
    assert seen_past(pts, [_view(depth)] * 3, 0.07, 0.5, 0.005).tolist() == [3, 0, 0, 3, 0]
    seen: list[tuple[np.ndarray, list[int]]] = []
    with observing_seen_past(lambda p, counts: seen.append((p, counts.tolist()))):  # the diagnostics' observer point
        assert seen_past(pts, [_view(depth)] * 3, 0.07, 0.5, 0.005).tolist() == [3, 0, 0, 3, 0]
    seen_past(pts, [_view(depth)] * 3, 0.07, 0.5, 0.005)
    assert len(seen) == 1 and np.array_equal(seen[0][0], pts) and seen[0][1] == [3, 0, 0, 3, 0]
