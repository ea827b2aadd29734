"""Shared set-up for planning tests: the hand-written vine in front of the robot."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from core.cut import Cut
from planning.tasks import MotionPlanner
from sim_hw.geometry import point_at, tangent_at
from sim_hw.planning_scene import planning_world, to_base
from sim_hw.sim import SimRobot, build_sim
from sim_hw.vine_yaml import load_vine_file

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "vines" / "two_regions.yaml"


def example_sim() -> SimRobot:
    return build_sim(vine=load_vine_file(EXAMPLE))


def target_on(sim: SimRobot, organ: int, s: float, name: str = "") -> Cut:
    o = sim.vine.organs[organ]
    Tb = np.linalg.inv(sim.world.T_world_base)
    return Cut(to_base(sim.world, point_at(o.points, s)[None])[0], Tb[:3, :3] @ tangent_at(o.points, s), name)


def planner_for(sim: SimRobot, **cfg) -> MotionPlanner:
    cw = planning_world(sim.world, sim.robot)
    return MotionPlanner(sim.robot, cw, rng=np.random.default_rng(0))
