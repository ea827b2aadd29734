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


def test_a_voxel_two_layers_fill_leaves_the_scene_whole_or_stays(robot: RobotModel) -> None:
    """The scanned surface and the model's back of it fill one 6 mm voxel, 6 mm apart: the removed wood's model lies 2
    mm from the scanned centroid (the one that stands for the voxel) and 7 mm from the model's. The voxel goes from both
    layers, so the model's centroid and its wider padding do not come to stand for it."""
    fused, hidden = np.array([[0.4025, 0.1025, 0.5045]] * 3), np.array([[0.4065, 0.1055, 0.5075]] * 3)
    s = _scene(robot)
    s.add_points(fused, "fused")
    s.add_points(hidden, "hidden")
    assert len(s.points) == 1 and np.allclose(s.points, fused[:1])
    assert s.clear_near(np.array([[0.4005, 0.1025, 0.5045]]), radius_m=0.004) == 1
    assert len(s.points) == 0 and len(s.layer_points("hidden")) == 0
    s.add_points(fused, "fused")
    s.add_points(hidden, "hidden")
    assert s.clear_near(np.array([[0.4095, 0.1055, 0.5075]]), radius_m=0.005) == 0  # near the model's copy only: stays
    assert len(s.layer_points("fused")) == len(s.layer_points("hidden")) == 1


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


def test_hidden_wood_the_scan_saw_empty_is_left_out_and_each_layer_has_its_padding(robot: RobotModel) -> None:
    s = PerceivedScene(lambda: CollisionWorld(robot), voxel_m=0.006, padding_m={"fused": 0.0}, hidden_past_views=2)
    depth = np.zeros((40, 40))
    depth[:, :20] = 0.30  # the wall the scan saw, on the image's left half
    wall = np.column_stack([np.full(50, -0.05), np.linspace(-0.02, 0.02, 50), np.full(50, 0.30)])
    s.add_fused(np.repeat(wall, 3, axis=0), center=np.array([-0.05, 0.0, 0.3]), radius_m=0.2,
                views=[_view(depth)] * 3, depth_range_m=(0.07, 0.5))
    behind = np.array([[-0.05, 0.0, 0.33]] * 2)  # the model's back of the wall: hidden from every view
    in_front = np.array([[-0.05, 0.0, 0.25]] * 2)  # the model off the wood, where all three views saw empty space
    assert s.add_hidden(np.vstack([behind, in_front])) == 1
    assert np.allclose(s.layer_points("hidden"), behind[:1])
    s.add_points(np.array([[0.2, 0.1, 0.4]] * 2), "detect")
    w = s.world()
    radii = dict(zip(map(tuple, np.round(w.vine_centers, 4)), w.vine_radii, strict=True))
    assert radii[(-0.05, 0.0, 0.33)] == pytest.approx(0.003 + w.cfg.vine_padding_m)  # the model: the default padding
    assert radii[(0.2, 0.1, 0.4)] == pytest.approx(0.003 + w.cfg.vine_padding_m)  # the detect depth: the same
    wall_r = [r for c, r in radii.items() if abs(c[2] - 0.30) < 1e-6]
    assert wall_r and np.allclose(wall_r, 0.003)  # the scanned surface: no padding
    with pytest.raises(ValueError, match="padding_m"):
        PerceivedScene(lambda: CollisionWorld(robot), padding_m={"lidar": 0.0})


def test_forget_cut_keeps_the_kept_cane_beside_the_removed_wood(robot: RobotModel) -> None:
    # an arm cut at z 0.50 above where a cane leaves it; the cane runs up beside the arm, 12 mm from its axis (its
    # surface 2 mm from the arm's)
    def scene() -> PerceivedScene:
        s = _scene(robot)
        s.add_points(_rod(0.40, 0.40, 0.70), "fused")
        s.add_points(_rod(0.412, 0.46, 0.70, rng=np.random.default_rng(5)), "fused")
        return s

    def cane_voxels(s: PerceivedScene) -> int:
        pts = s.points
        return int(np.sum((np.hypot(pts[:, 0] - 0.412, pts[:, 1] - 0.1) < 0.0065) & (pts[:, 2] > 0.52)))

    removes = _rod(0.40, 0.506, 0.70, n=400, rng=np.random.default_rng(6))  # the model of the arm above the cut
    keeps = _rod(0.412, 0.46, 0.70, n=400, rng=np.random.default_rng(7))  # the model of the cane
    at, up = np.array([0.40, 0.1, 0.50]), np.array([0.0, 0.0, 1.0])
    before = cane_voxels(scene())
    cylinder, model, both = scene(), scene(), scene()
    cylinder.forget_cut(at, up)  # no model: a cylinder round the axis takes the cane too
    model.forget_cut(at, up, removes)  # the removed surface: the cane's side facing the arm goes with it
    both.forget_cut(at, up, removes, keeps)  # and what the model says stays: the cane stays whole
    for s in (model, both):
        pts = s.points
        assert not np.any((np.hypot(pts[:, 0] - 0.40, pts[:, 1] - 0.1) < 0.004) & (pts[:, 2] > 0.52))  # the arm is gone
    assert cane_voxels(cylinder) == 0
    assert cane_voxels(model) < before
    assert cane_voxels(both) >= 0.95 * before


def test_forget_cut_with_a_view_after_the_cut_forgets_only_what_the_view_sees_past(robot: RobotModel) -> None:
    # the model says the cut removed two rods above it; the camera after the cut sees the first gone (its depth lies
    # behind where the rod stood) and the second still standing (its depth on the rod), the third out of its image
    s = PerceivedScene(lambda: CollisionWorld(robot), voxel_m=0.006)
    rods = [_rod(x, 0.15, 0.3, rng=np.random.default_rng(i)) + [0.0, -0.1, 0.0] for i, x in enumerate((-0.05, 0.05))]
    far = _rod(0.9, 0.15, 0.3, rng=np.random.default_rng(9)) + [0.0, -0.1, 0.0]  # outside the 40 x 40 px image
    for r in (*rods, far):
        s.add_points(r, "fused")
    # the camera at the origin looking along +z sees the rods end on (x right, y down): put each rod along z
    depth = np.zeros((40, 40))
    depth[:, :20] = 0.45  # the left rod is gone: the view sees the row behind it
    view = _view(depth)  # the right rod still stands: its depth is its own (set below)
    pts_right = s.points[s.points[:, 0] > 0.0]
    pts_right = pts_right[pts_right[:, 0] < 0.5]
    # the right half's depth: the standing rod's nearest surface at every pixel it covers, nothing elsewhere
    u = np.floor(40.0 * pts_right[:, 0] / pts_right[:, 2] + 20.0).astype(int)
    v = np.floor(40.0 * pts_right[:, 1] / pts_right[:, 2] + 20.0).astype(int)
    ok = (u >= 20) & (u < 40) & (v >= 0) & (v < 40)
    for uu, vv, z in zip(u[ok], v[ok], pts_right[ok, 2], strict=True):
        if depth[vv, uu] == 0.0 or z < depth[vv, uu]:
            depth[vv, uu] = z
    removes = np.vstack([*rods, far])
    n_left, n_far = (len(s.points[np.abs(s.points[:, 0] - x) < 0.01]) for x in (-0.05, 0.9))
    s.forget_cut(np.array([0.0, -0.1, -0.01]), np.array([0.0, 0.0, 1.0]), removes, views=[view],
                 depth_range_m=(0.0, 0.5), stump_radius_m=0.0)
    pts = s.points
    assert len(pts[np.abs(pts[:, 0] + 0.05) < 0.01]) == 0 < n_left  # the left rod: seen gone
    assert len(pts[np.abs(pts[:, 0] - 0.9) < 0.01]) == n_far  # out of view: stays
    right = pts[np.abs(pts[:, 0] - 0.05) < 0.01]
    assert len(right) >= 0.5 * len(pts_right[ok])  # the front of the standing rod stays: the view saw it there
