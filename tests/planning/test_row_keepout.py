"""The keep-out in the row's plane under the wire: an unseen trunk is not free space, space the cameras saw through
is, and the cuts near the cordon stay open."""

from __future__ import annotations

import numpy as np
import pytest

from core.cut import Cut
from planning.collision import CollisionWorld
from planning.config import CollisionConfig
from planning.ik import IKSolver
from planning.scene import DepthView, PerceivedScene
from planning.tasks import MotionPlanner
from sim_hw.config import SimConfig
from sim_hw.geometry import point_at, tangent_at
from sim_hw.planning_scene import organ_surface_points, planning_world, to_base
from sim_hw.sim import build_sim


def _sim():
    cfg = SimConfig()
    cfg.seed = 5  # the trunk rises at the end of the cordon, under the wire
    return build_sim(cfg)


def _facing_row(p: np.ndarray) -> np.ndarray:
    """A blade-centre pose at p with the tool axis pointing away from the robot (base +x)."""
    T = np.eye(4)
    z, x = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = p
    return T


def _in_trunk(sim) -> np.ndarray:
    """A configuration with the jaws in the trunk, 20 cm under the wire."""
    trunk = sim.vine.organs[1].points[0].copy()  # the cordon organ starts with its trunk, on the ground
    trunk[2] = sim.vine.structures.wire_height - 0.2
    p = to_base(sim.world, trunk[None])[0]
    qs = IKSolver(sim.robot).solve(_facing_row(p - [0.02, 0.0, 0.0]), sim.robot.named("detect"),
                                   rng=np.random.default_rng(0), axis_only=True)
    assert qs
    return qs[0]


def test_the_jaws_in_an_unseen_trunk_are_in_the_row_keepout() -> None:
    sim = _sim()
    q = _in_trunk(sim)
    assert any(o == "organ:1:cordon" for _, o in sim.world.contacts(q)), "the referee: the jaws are in the trunk"
    # the detect poses saw the cordon and the canes, not the trunk: the perceived scene has no points there
    seen = organ_surface_points(sim.vine)
    seen = seen[seen[:, 2] > sim.vine.structures.wire_height - 0.08]
    off = planning_world(sim.world, sim.robot, CollisionConfig(), vine_points_world=seen)
    assert off.is_valid(q) and not len(off.keepout_centers), "a world of known geometry has no keep-out"
    on = planning_world(sim.world, sim.robot, CollisionConfig(), vine_points_world=seen, keepout=True)
    assert not on.is_valid(q)
    assert {o for _, o in on.contacts(q)} == {"row_keepout"}
    off = planning_world(sim.world, sim.robot, CollisionConfig(row_keepout=False), vine_points_world=seen, keepout=True)
    assert off.is_valid(q)


def _camera_at(eye: np.ndarray, look: np.ndarray) -> np.ndarray:
    """The optical frame (z forward, y down) at ``eye`` looking at ``look`` (base frame, z up)."""
    z = (look - eye) / np.linalg.norm(look - eye)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = eye
    return T


def test_keepout_cells_two_views_saw_through_leave_the_scene_and_those_behind_a_surface_stay() -> None:
    sim = _sim()
    q = _in_trunk(sim)
    scene = PerceivedScene(lambda: planning_world(sim.world, sim.robot, CollisionConfig(),
                                                  vine_points_world=np.zeros((0, 3)), keepout=True))
    total = scene.keepout_left
    assert total > 100 and not scene.world().is_valid(q)
    tcp = sim.robot.fk(q, "shears_tcp")[:3, 3]
    T = _camera_at(tcp - [0.25, 0.0, 0.0], tcp + [0.03, 0.0, 0.0])
    empty = DepthView(np.zeros((240, 424), np.float32), 213.0, 213.0, 211.5, 119.5, T)  # no return: open space
    assert scene.see([empty]) == 0, "one view is not enough"
    assert scene.see([empty]) > 0
    left = scene.keepout_left
    assert left < total
    assert scene.world().is_valid(q), "the cameras saw through where the jaws are"
    # a surface 10 cm in front of the camera hides what lies behind it: nothing more leaves
    wall = DepthView(np.full((240, 424), 0.10, np.float32), 213.0, 213.0, 211.5, 119.5, _camera_at(
        tcp - [0.25, 0.3, 0.0], tcp + [0.03, -0.3, 0.0]))
    assert scene.see([wall, wall]) == 0 and scene.keepout_left == left


def test_a_ventral_clean_cut_next_to_the_cordon_plans_with_the_keepout() -> None:
    sim = _sim()
    spur = next(o for o in sim.vine.organs.values() if o.kind == "spur" and o.points[-1][2] < o.points[0][2] - 0.05)
    Tb = np.linalg.inv(sim.world.T_world_base)
    s = sim.vine.organs[1].radii.max() + 0.012  # a clean cut at the spur's base, just off the cordon
    target = Cut(to_base(sim.world, point_at(spur.points, s)[None])[0], Tb[:3, :3] @ tangent_at(spur.points, s), "1.1.1")
    w = planning_world(sim.world, sim.robot, CollisionConfig(), keepout=True)
    assert len(w.keepout_centers)
    res = MotionPlanner(sim.robot, w, rng=np.random.default_rng(0)).plan_to_cut(sim.robot.named("detect"), target)
    assert res.ok, res.message


def test_a_keepout_under_a_vertical_wire_and_a_wrong_seen_mask_are_refused_by_name(robot) -> None:
    w = CollisionWorld(robot)
    with pytest.raises(ValueError, match="row keep-out"):
        w.add_row_keepout(np.array([0.4, 0.0, 0.4]), np.array([0.4, 0.0, 0.9]), -0.5)
    n = w.add_row_keepout(np.array([0.4, -0.5, 0.4]), np.array([0.4, 0.5, 0.4]), -0.5)
    assert n == len(w.keepout_centers) > 0
    with pytest.raises(ValueError, match="seen"):
        w.clear_keepout(np.zeros(n + 1, bool))
    mask = w.keepout_centers[:, 2] > 0.0
    assert w.clear_keepout(mask) == mask.sum() and len(w.keepout_centers) == n - mask.sum()


def test_the_keepout_boxes_cover_exactly_the_cells_still_in(robot) -> None:
    w = CollisionWorld(robot)
    n = w.add_row_keepout(np.array([0.45, -0.6, 0.45]), np.array([0.35, 0.6, 0.45]), -0.45)
    assert len(w._keepout_boxes) <= 8, "an unseen keep-out is a few boxes"
    rng = np.random.default_rng(4)
    w.clear_keepout(rng.uniform(size=n) < 0.3)
    centers, cell = w.keepout_centers, w.cfg.row_keepout_cell_m
    R = w._keepout_R
    pts = rng.uniform(centers.min(axis=0) - cell, centers.max(axis=0) + cell, (3000, 3))
    t = np.array([obj.getTranslation() for _, obj, _ in w._keepout_boxes])
    rot = np.array([obj.getRotation() for _, obj, _ in w._keepout_boxes])
    half = np.array([np.asarray(geom.side) / 2.0 for geom, _, _ in w._keepout_boxes])
    local = np.einsum("pbi,bij->pbj", pts[:, None, :] - t[None], rot)
    in_boxes = np.any(np.all(np.abs(local) <= half[None] + 1e-9, axis=2), axis=1)
    in_cells = np.any(np.all(np.abs((pts[:, None, :] - centers[None]) @ R) <= cell / 2.0 + 1e-9, axis=2), axis=1)
    assert in_cells.sum() > 100 and (~in_cells).sum() > 100
    assert np.array_equal(in_boxes, in_cells)
