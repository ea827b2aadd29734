"""Planning data types: joint trajectories and plan results."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from planning.robot_model import JOINT_NAMES


@dataclass(frozen=True)
class JointTrajectory:
    """A timed joint trajectory: samples at times ``t`` (s, from 0, strictly increasing) with positions
    ``q`` (rad), velocities ``qd`` (rad/s) and accelerations ``qdd`` (rad/s^2), each of shape (N, 7).

    Between samples: cubic Hermite on (q, qd), acceleration linear (see ``sample``). Construction validates shapes, order and
    finiteness and raises ValueError naming the field.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    joint_names: tuple[str, ...] = JOINT_NAMES

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1 or t.size < 1:
            raise ValueError(f"trajectory.t: expected a 1-D array of at least 1 time, got shape {t.shape}")
        n = t.size
        arrays = {}
        for name in ("q", "qd", "qdd"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.shape != (n, len(self.joint_names)):
                raise ValueError(f"trajectory.{name}: expected shape ({n}, {len(self.joint_names)}), got {a.shape}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"trajectory.{name}: contains non-finite values")
            arrays[name] = a
        if not np.all(np.isfinite(t)):
            raise ValueError("trajectory.t: contains non-finite values")
        if abs(t[0]) > 1e-9:
            raise ValueError(f"trajectory.t: must start at 0, starts at {t[0]}")
        if n > 1 and np.any(np.diff(t) <= 0.0):
            raise ValueError("trajectory.t: times must be strictly increasing")
        if tuple(self.joint_names) != JOINT_NAMES:
            raise ValueError(f"trajectory.joint_names: expected {JOINT_NAMES}, got {tuple(self.joint_names)}")
        object.__setattr__(self, "t", t)
        for name, a in arrays.items():
            object.__setattr__(self, name, a)

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    @classmethod
    def hold(cls, q: np.ndarray) -> JointTrajectory:
        """A zero-length trajectory that holds q."""
        q = np.asarray(q, dtype=float).reshape(1, -1)
        z = np.zeros_like(q)
        return cls(np.zeros(1), q, z, z.copy())

    def sample(self, time: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd) at ``time`` (clamped to [0, duration]): position and velocity from the cubic Hermite
        on (q, qd) of the interval, acceleration linear between the samples' (the samples are dense, 10 ms,
        so this follows what a controller streaming them commands)."""
        t, q, qd, qdd = self.t, self.q, self.qd, self.qdd
        if time <= 0.0 or t.size == 1:
            return q[0].copy(), qd[0].copy(), qdd[0].copy()
        if time >= t[-1]:
            return q[-1].copy(), qd[-1].copy(), qdd[-1].copy()
        i = int(np.searchsorted(t, time, side="right") - 1)
        h = t[i + 1] - t[i]
        s = (time - t[i]) / h
        p0, p1, m0, m1 = q[i], q[i + 1], qd[i] * h, qd[i + 1] * h
        s2, s3 = s * s, s * s * s
        pos = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * m1
        vel = ((6 * s2 - 6 * s) * p0 + (3 * s2 - 4 * s + 1) * m0 + (-6 * s2 + 6 * s) * p1 + (3 * s2 - 2 * s) * m1) / h
        acc = (1 - s) * qdd[i] + s * qdd[i + 1]
        return pos, vel, acc


class FailureReason(StrEnum):
    IK = "ik"
    COLLISION = "collision"
    CARTESIAN_INCOMPLETE = "cartesian_incomplete"
    TIMEOUT = "timeout"
    LIMITS = "limits"


@dataclass
class PlanResult:
    """Either a path and its trajectory (success; planners inside a task may leave the timing to the task)
    or a failure reason with a message."""

    trajectory: JointTrajectory | None = None
    reason: FailureReason | None = None
    path: np.ndarray | None = None  # the geometric path (N, 7) the trajectory times
    message: str = ""
    planner: str = ""
    cost: float = float("inf")
    info: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.reason is None and (self.trajectory is not None or self.path is not None)
