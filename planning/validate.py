"""The trajectory validator: every trajectory is checked before it is executed."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from planning.collision import CollisionWorld
from planning.robot_model import JOINT_NAMES, RobotModel
from planning.types import FailureReason, JointTrajectory


@dataclass
class ValidationReport:
    ok: bool
    reason: FailureReason | None = None
    message: str = ""
    checked_configurations: int = 0
    contacts: list[tuple[str, str]] = field(default_factory=list)


def validate_trajectory(robot: RobotModel, traj: JointTrajectory, q_start: np.ndarray | None = None,
                        world: CollisionWorld | None = None, resolution_rad: float = 0.01,
                        tolerance: float = 0.01, start_tolerance_rad: float = 0.01) -> ValidationReport:
    """Limits (position, velocity, acceleration), continuity, start state and collisions at fine resolution.

    Velocities and accelerations are checked on the samples and on their finite differences, so a
    trajectory whose ``qd`` does not match its ``q`` is caught.
    """
    if q_start is not None:
        gap = np.abs(traj.q[0] - np.asarray(q_start, float))
        if np.max(gap) > start_tolerance_rad:
            j = int(np.argmax(gap))
            return ValidationReport(False, FailureReason.LIMITS,
                                    f"starts {gap[j]:.4f} rad from the current state on {JOINT_NAMES[j]}")
    lo, hi = robot.lower - 1e-9, robot.upper + 1e-9
    bad = np.argwhere((traj.q < lo) | (traj.q > hi))
    if len(bad):
        i, j = bad[0]
        bounds = f"[{robot.lower[j]:.3f}, {robot.upper[j]:.3f}]"
        return ValidationReport(False, FailureReason.LIMITS, f"{JOINT_NAMES[j]} position {traj.q[i, j]:.4f} outside {bounds}")
    vmax = robot.vmax * (1 + tolerance)
    amax = robot.amax * (1 + tolerance)
    for name, arr, lim in (("velocity", traj.qd, vmax), ("acceleration", traj.qdd, amax)):
        over = np.argwhere(np.abs(arr) > lim)
        if len(over):
            i, j = over[0]
            return ValidationReport(False, FailureReason.LIMITS,
                                    f"{JOINT_NAMES[j]} {name} {arr[i, j]:.4f} beyond {lim[j]:.4f} at t={traj.t[i]:.3f}")
    if len(traj.t) > 1:
        dt = np.diff(traj.t)[:, None]
        fd_v = np.diff(traj.q, axis=0) / dt
        if np.any(np.abs(fd_v) > vmax * 1.02 + 1e-6):
            i, j = np.argwhere(np.abs(fd_v) > vmax * 1.02 + 1e-6)[0]
            return ValidationReport(False, FailureReason.LIMITS,
                                    f"discontinuity: {JOINT_NAMES[j]} moves {fd_v[i, j] * dt[i, 0]:.4f} rad in {dt[i, 0]:.4f} s")
        fd_a = np.diff(traj.qd, axis=0) / dt
        if np.any(np.abs(fd_a) > amax * 1.05 + 1e-6):
            i, j = np.argwhere(np.abs(fd_a) > amax * 1.05 + 1e-6)[0]
            return ValidationReport(False, FailureReason.LIMITS,
                                    f"velocity jump on {JOINT_NAMES[j]}: {fd_a[i, j]:.3f} rad/s^2 at t={traj.t[i]:.3f}")
        if np.max(np.abs(traj.qd[0])) > 1e-6 or np.max(np.abs(traj.qd[-1])) > 1e-6:
            return ValidationReport(False, FailureReason.LIMITS, "trajectory does not start and end at rest")
    checked = 0
    if world is not None:
        qs = densify(traj.q, resolution_rad)
        for q in qs:
            checked += 1
            if world.in_collision(q):
                c = world.contacts(q) or [("?", "?")]
                return ValidationReport(False, FailureReason.COLLISION, f"{c[0][0]} touches {c[0][1]}", checked, c)
    return ValidationReport(True, checked_configurations=checked)


def densify(path: np.ndarray, resolution: float) -> np.ndarray:
    """Waypoints with at most ``resolution`` rad between neighbours on any joint."""
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / resolution)))
        for k in range(1, n + 1):
            out.append(a + (b - a) * (k / n))
    return np.array(out)
