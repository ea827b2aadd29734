"""Time parameterisation: jerk-limited point-to-point moves with ruckig."""

from __future__ import annotations

import numpy as np
from ruckig import InputParameter, Result, Ruckig, Trajectory

from planning.robot_model import RobotModel
from planning.types import JointTrajectory


def ptp_trajectory(robot: RobotModel, q0: np.ndarray, q1: np.ndarray, dt: float = 0.01,
                   velocity_scale: float = 1.0) -> JointTrajectory:
    """A time-synchronised, jerk-limited move from rest at q0 to rest at q1 (ruckig), sampled every dt."""
    q0 = robot.check_q(q0, "q0")
    q1 = robot.check_q(q1, "q1")
    if not robot.within_limits(q1):
        raise ValueError(f"q1: outside the joint limits: {np.round(q1, 4).tolist()}")
    if not 0 < velocity_scale <= 1:
        raise ValueError(f"velocity_scale: expected (0, 1], got {velocity_scale}")
    inp = InputParameter(7)
    inp.current_position = q0.tolist()
    inp.current_velocity = [0.0] * 7
    inp.current_acceleration = [0.0] * 7
    inp.target_position = q1.tolist()
    inp.target_velocity = [0.0] * 7
    inp.target_acceleration = [0.0] * 7
    inp.max_velocity = (robot.vmax * velocity_scale).tolist()
    inp.max_acceleration = robot.amax.tolist()
    inp.max_jerk = robot.jmax.tolist()
    traj = Trajectory(7)
    result = Ruckig(7).calculate(inp, traj)
    if result not in (Result.Working, Result.Finished):
        raise RuntimeError(f"ruckig could not time the move: {result}")
    duration = float(traj.duration)
    if duration <= 0.0:
        return JointTrajectory.hold(q1)
    n = max(2, int(np.ceil(duration / dt)) + 1)
    ts = np.linspace(0.0, duration, n)
    samples = [traj.at_time(float(t)) for t in ts]
    q = np.array([s[0] for s in samples])
    qd = np.array([s[1] for s in samples])
    qdd = np.array([s[2] for s in samples])
    q[0], qd[0], qdd[0] = q0, 0.0, 0.0
    q[-1], qd[-1], qdd[-1] = q1, 0.0, 0.0
    return JointTrajectory(ts, q, qd, qdd)
