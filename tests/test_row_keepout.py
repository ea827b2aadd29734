"""The keep-out in the row's plane under the wire: an unseen trunk is not free space, and the cuts near the cordon
stay open."""

from __future__ import annotations

import numpy as np
import pytest

from planning.collision import CollisionWorld
from planning.config import CollisionConfig
from planning.ik import IKSolver
from planning.tasks import CutTarget, MotionPlanner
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


def test_the_jaws_in_an_unseen_trunk_are_in_the_row_keepout() -> None:
    sim = _sim()
    trunk = sim.vine.organs[1].points[0].copy()  # the cordon organ starts with its trunk, on the ground
    trunk[2] = sim.vine.structures.wire_height - 0.2
    p = to_base(sim.world, trunk[None])[0]
    qs = IKSolver(sim.robot).solve(_facing_row(p - [0.02, 0.0, 0.0]), sim.robot.named("detect"),
                                   rng=np.random.default_rng(0), axis_only=True)
    assert qs
    q = qs[0]
    assert any(o == "organ:1:cordon" for _, o in sim.world.contacts(q)), "the referee: the jaws are in the trunk"
    # the detect poses saw the cordon and the canes, not the trunk: the perceived scene has no points there
    seen = organ_surface_points(sim.vine)
    seen = seen[seen[:, 2] > sim.vine.structures.wire_height - 0.08]
    off = planning_world(sim.world, sim.robot, CollisionConfig(row_keepout=False), vine_points_world=seen)
    assert off.is_valid(q)
    on = planning_world(sim.world, sim.robot, CollisionConfig(), vine_points_world=seen)
    assert not on.is_valid(q)
    assert {o for _, o in on.contacts(q)} == {"row_keepout"}


def test_a_ventral_clean_cut_next_to_the_cordon_plans_with_the_keepout() -> None:
    sim = _sim()
    spur = next(o for o in sim.vine.organs.values() if o.kind == "spur" and o.points[-1][2] < o.points[0][2] - 0.05)
    Tb = np.linalg.inv(sim.world.T_world_base)
    s = sim.vine.organs[1].radii.max() + 0.012  # a clean cut at the spur's base, just off the cordon
    target = CutTarget(to_base(sim.world, point_at(spur.points, s)[None])[0], Tb[:3, :3] @ tangent_at(spur.points, s), "1.1.1")
    w = planning_world(sim.world, sim.robot, CollisionConfig())
    assert any(ob.name == "row_keepout" for _, _, ob in w._static)
    res = MotionPlanner(sim.robot, w, rng=np.random.default_rng(0)).plan_to_cut(sim.robot.named("detect"), target)
    assert res.ok, res.message


def test_a_keepout_under_a_vertical_wire_is_refused_by_name(robot) -> None:
    w = CollisionWorld(robot)
    with pytest.raises(ValueError, match="row keep-out"):
        w.add_row_keepout(np.array([0.4, 0.0, 0.4]), np.array([0.4, 0.0, 0.9]), -0.5)
