"""A stop keeps the arm within its velocity and acceleration limits from any state: the property over random states
and over every state of planned motions, for the planner's stop (the ROS 2 adapter sends it) and the fake's."""

from __future__ import annotations

import numpy as np
import pytest

from planning.robot_model import RobotModel
from planning.timing import STOP_JERK_CAP, ptp_trajectory, ruckig_stop, smooth_stop, stop_jerk, toppra_trajectory
from tests.simtools import small_sim


def _profile(robot: RobotModel, q, qd, qdd, n: int = 600) -> tuple[np.ndarray, np.ndarray, float]:
    """The stop's velocities and accelerations at n instants, and its duration."""
    traj = ruckig_stop(robot, q, qd, qdd)
    ts = np.linspace(0.0, traj.duration, n)
    samples = [traj.at_time(float(t)) for t in ts]
    return np.array([s[1] for s in samples]), np.array([s[2] for s in samples]), float(traj.duration)


def _random_states(robot: RobotModel, n: int, seed: int):
    rng = np.random.default_rng(seed)
    q = robot.named("detect")
    for _ in range(n):
        speed = rng.uniform(0.0, 1.0) ** 0.3  # most near full speed, where a stop can overshoot
        yield q, rng.uniform(-1.0, 1.0, 7) * robot.vmax * speed, rng.uniform(-1.0, 1.0, 7) * robot.amax


def test_a_stop_from_any_state_stays_within_the_velocity_and_acceleration_limits(robot: RobotModel) -> None:
    for q, qd, qdd in _random_states(robot, 300, seed=7):
        v, a, _ = _profile(robot, q, qd, qdd)
        # only a joint at its limit still accelerating hard can pass it, by qdd^2 / 2j at the capped jerk
        slack = qdd ** 2 / (2.0 * STOP_JERK_CAP * robot.jmax) * (qd * qdd > 0)
        assert np.all(np.abs(v) <= robot.vmax + slack + 1e-9)
        assert np.all(np.abs(a) <= robot.amax * (1 + 1e-9))
        assert np.allclose(v[-1], 0.0, atol=1e-9)


def test_the_jerk_gives_way_only_where_the_velocity_limit_needs_it(robot: RobotModel) -> None:
    slow = np.full(7, 0.2)
    assert np.allclose(stop_jerk(robot, slow, robot.amax), robot.jmax)  # room to ramp the acceleration down
    assert np.allclose(stop_jerk(robot, robot.vmax * 0.95, -robot.amax), robot.jmax)  # decelerating already
    near = robot.vmax * 0.95
    j = stop_jerk(robot, near, robot.amax)
    assert np.all(j > robot.jmax) and np.allclose(near + robot.amax ** 2 / (2 * j), robot.vmax)
    assert np.allclose(stop_jerk(robot, robot.vmax, robot.amax), STOP_JERK_CAP * robot.jmax)


@pytest.mark.parametrize("kind", ["ptp", "toppra"])
def test_a_stop_from_every_state_of_a_planned_motion_stays_within_the_limits(robot: RobotModel, kind: str) -> None:
    q0, q1 = robot.named("fold"), robot.named("detect")
    tr = ptp_trajectory(robot, q0, q1) if kind == "ptp" else toppra_trajectory(robot, np.linspace(q0, q1, 12))
    for i in range(0, len(tr.t), 3):
        stop = smooth_stop(robot, tr.q[i], tr.qd[i], tr.qdd[i])
        assert np.all(np.abs(stop.qd) <= robot.vmax * (1 + 1e-6)), (kind, i)
        assert np.all(np.abs(stop.qdd) <= robot.amax * (1 + 1e-6)), (kind, i)
        assert np.allclose(stop.qd[-1], 0.0, atol=1e-9)


def test_the_fake_arm_stops_within_its_limits_from_full_speed_and_acceleration() -> None:
    """The fake's controller, told to stop while its joints still speed up near their limit, records no
    limit violation (its referee's tolerance is 2 %; the stop before peaked at 1.5 times the limit)."""
    for seed in range(5):
        sim = small_sim()
        rng = np.random.default_rng(seed)
        sim.arm.qd = rng.choice([-1.0, 1.0], 7) * sim.robot.vmax * 0.9
        sim.arm.qdd = np.sign(sim.arm.qd) * sim.robot.amax
        sim.arm.stop()
        for _ in range(200):
            sim.clock.advance(sim.clock.step_s)
            if np.all(sim.arm.qd == 0.0):
                break
        assert np.all(sim.arm.qd == 0.0)
        assert [v for v in sim.arm.violations if v.kind in ("velocity", "acceleration")] == []
