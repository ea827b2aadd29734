"""What the leaf tests share: a small mission on the fake, a leaf set up against it, and ticking it until it is done
(with or without the simulated clock moving between ticks)."""

from __future__ import annotations

import py_trees
from py_trees.common import Status

from tests.mission_helpers import small_config


def fake_mission(faults: list[str] | None = None, rules=None, **mission):
    """The runner, simulator and event log of a small mission on the fake, its blackboard initialised; ``rules``
    replaces the rules stage, ``mission`` sets fields of the mission config (``max_region_distance_m=0.3``)."""
    from mission.sim_mission import build_sim_mission

    cfg = small_config()
    for k, v in mission.items():
        setattr(cfg.mission, k, v)
    return build_sim_mission(cfg, faults=faults, rules=rules)


def leaf(behaviour: py_trees.behaviour.Behaviour, runner) -> py_trees.behaviour.Behaviour:
    """``behaviour`` set up with the runner's hardware and services, as the tree sets up its leaves."""
    behaviour.setup(hardware=runner.hardware, services=runner.services)
    return behaviour


def tick_until_done(behaviour, limit: int = 100) -> Status:
    """Tick ``behaviour`` until it is no longer RUNNING (at most ``limit`` ticks), the clock standing still."""
    for _ in range(limit):
        behaviour.tick_once()
        if behaviour.status != Status.RUNNING:
            return behaviour.status
    return behaviour.status


def run_counting(runner, behaviour, dt: float = 0.05, limit: int = 2000) -> tuple[Status, int]:
    """Tick ``behaviour``, advancing the simulated clock by ``dt`` after each RUNNING tick, until it is done; its
    status and how many ticks it was RUNNING."""
    for n in range(limit):
        behaviour.tick_once()
        if behaviour.status != Status.RUNNING:
            return behaviour.status, n
        runner.advance(dt)
    return behaviour.status, limit


def run(runner, behaviour, dt: float = 0.05, limit: int = 2000) -> Status:
    """``run_counting``'s status."""
    return run_counting(runner, behaviour, dt, limit)[0]
