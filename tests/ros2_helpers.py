"""Shared pieces of the ROS 2 tests: a private domain per test, the simulated nodes, connected adapters."""

from __future__ import annotations

import contextlib
import itertools
import os
import time

_counter = itertools.count()


def next_domain() -> int:
    """A ROS_DOMAIN_ID no other test of this run uses (1..99, offset by the process id so two runs on one
    machine rarely meet; discovery stays on localhost anyway)."""
    return 1 + (os.getpid() * 13 + next(_counter)) % 99


def small_sim_config(seed: int = 1, width: int = 212, height: int = 120):
    from sim_hw.config import SimConfig

    cfg = SimConfig(seed=seed)
    cfg.camera.width, cfg.camera.height = width, height
    cfg.procedural.regions_per_side = (2, 3)
    return cfg


def ros_config(domain: int | None = None):
    from hardware.ros2.config import Ros2Config

    return Ros2Config.for_sim(next_domain() if domain is None else domain)


@contextlib.contextmanager
def sim_nodes(ros_cfg, faults=None, sim_cfg=None, node_cfg=None):
    from sim_hw.ros_nodes import SimRobotNodes

    nodes = SimRobotNodes(sim_cfg or small_sim_config(), None, ros_cfg, node_cfg, faults=faults)
    nodes.start()
    try:
        yield nodes
    finally:
        nodes.stop()


@contextlib.contextmanager
def connected(ros_cfg, robot, ready: bool = True):
    from hardware.ros2.robot import connect

    rr = connect(ros_cfg, robot)
    try:
        if ready:
            rr.wait_ready(20.0)
        yield rr
    finally:
        rr.close()


def wait_until(predicate, timeout_s: float = 10.0, period_s: float = 0.01) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period_s)
    return bool(predicate())


def wait_done(motion_or_action, timeout_s: float = 15.0):
    assert wait_until(lambda: motion_or_action.status().done, timeout_s), "did not finish in time"
    return motion_or_action.status()
