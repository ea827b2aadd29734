"""Helpers for tests that need a fake robot placed against a hand-made vine."""

from __future__ import annotations

import numpy as np

from planning.robot_model import RobotModel
from sim_hw.config import BaseConfig, CameraConfig, SimConfig
from sim_hw.sim import SimRobot, build_sim
from sim_hw.vine import Vine
from sim_hw.vine_yaml import vine_from_dict
from sim_hw.world import base_transform

Q_WORK = np.array([0.0, 0.6, 0.0, 1.4, 0.0, 1.0, 0.0])  # shears pointing forward and down, away from the base


def tcp_world(robot: RobotModel, q: np.ndarray, base: BaseConfig) -> np.ndarray:
    return base_transform(base) @ robot.fk(q, "shears_tcp")


def vine_through(T_tcp: np.ndarray, axis: str = "y", radius_mm: float = 4.0, wire_height: float = 0.3,
                 extra_nodes: tuple[float, ...] = (0.02, 0.12, 0.24)) -> Vine:
    """A vine whose single cane crosses the blade centre along the tcp axis ``axis``.

    The cordon runs 0.3 m beyond the tcp; the cane leaves it, runs to 5 cm before the tcp and then straight
    through it. Nodes sit at the given arc lengths along the cane.
    """
    p = T_tcp[:3, 3]
    d = T_tcp[:3, {"x": 0, "y": 1, "z": 2}[axis]]
    c0 = p + np.array([0.0, 0.3, -0.25])
    cordon = [[c0[0] - 0.3, c0[1], c0[2]], [c0[0] + 0.3, c0[1], c0[2]]]
    start = c0 + np.array([0.0, 0.0, 0.0])
    a = p - 0.1 * d
    pts = [start.tolist(), a.tolist(), p.tolist(), (p + 0.1 * d).tolist(), (p + 0.2 * d).tolist()]
    length = float(np.sum(np.linalg.norm(np.diff(np.array(pts), axis=0), axis=1)))
    organs = [
        {"id": 1, "class": "cordon", "points": cordon, "radius_mm": 20},
        {"id": 2, "class": "cane", "parent": 1, "points": pts, "radius_mm": radius_mm},
    ]
    for k, s in enumerate(extra_nodes):
        organs.append({"id": 10 + k, "class": "node", "parent": 2, "at_m": min(s + length - 0.3, length)})
    data = {"name": "probe", "organs": organs, "wire": {"height_m": wire_height, "x_range_m": [p[0] - 1, p[0] + 1]}}
    return vine_from_dict(data)


def small_sim(vine: Vine | None = None, faults: list[str] | None = None, seed: int = 0,
              base: BaseConfig | None = None, q0: np.ndarray | None = None) -> SimRobot:
    cfg = SimConfig(seed=seed, camera=CameraConfig(width=96, height=64))
    if base is not None:
        cfg.base = base
    sim = build_sim(cfg, vine=vine, faults=faults)
    if q0 is not None:
        sim.arm.q = np.array(q0, float)
    return sim


def run_until_done(sim: SimRobot, handle, limit_s: float = 30.0, tick: float = 0.05) -> None:
    t_end = sim.clock.now() + limit_s
    while not handle.status().done and sim.clock.now() < t_end:
        sim.clock.advance(tick)
