"""Execution monitoring shared by the arm adapters (ros2_control over ROS 2, Kortex API): following error,
goal reached within tolerance, rest after a stop. Pure logic on measured joint states; no ROS here."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planning.robot_model import JOINT_NAMES
from planning.types import JointTrajectory


@dataclass(frozen=True)
class Tolerances:
    following_error_rad: float = np.radians(5.0)  # Kinova's actuator default following error
    goal_tolerance_rad: float = 0.005  # ros_kortex's goal tolerance
    goal_time_tolerance_s: float = 0.5  # ros_kortex's goal_time_tolerance
    stopped_velocity_rad_s: float = 0.01

    @classmethod
    def from_config(cls, cfg) -> Tolerances:
        return cls(float(np.radians(cfg.following_error_deg)), cfg.goal_tolerance_rad, cfg.goal_time_tolerance_s,
                   cfg.stopped_velocity_rad_s)


@dataclass(frozen=True)
class Verdict:
    succeeded: bool
    reason: str = ""


class TrajectoryTracker:
    """Compares joint states with the commanded trajectory (started at robot time ``t_start``).

    With ``anchor_window_s`` > 0 the trajectory was sent to start on arrival: its time origin moves to when
    the arm is seen leaving the start (less the command's own time to get there), within the window.
    ``latency_s`` is that measured latency (s, 0 when the arm left the start early), recorded also when it
    exceeds the window (the origin then stays at the send time and the following error judges the motion).

    ``update`` returns None while the motion goes on, ``Verdict(True)`` once the arm is within the goal
    tolerance and at rest after the trajectory's end, ``Verdict(False, reason)`` when a joint lags its
    command by more than the following error, or the goal is not reached within the goal time tolerance.
    """

    MOVED_RAD = 1e-4  # the arm counts as started once a joint is this far from the start

    def __init__(self, trajectory: JointTrajectory, t_start: float, tol: Tolerances, anchor_window_s: float = 0.0) -> None:
        self.trajectory = trajectory
        self.t_start = t_start
        self.tol = tol
        self.max_error_rad = 0.0
        self.progress = 0.0
        self.anchor_window_s = anchor_window_s
        self.anchored = anchor_window_s <= 0.0
        self.latency_s: float | None = None
        moved = np.max(np.abs(trajectory.q - trajectory.q[0]), axis=1) > self.MOVED_RAD
        self._t_moved = float(trajectory.t[int(np.argmax(moved))]) if moved.any() else 0.0

    def _moved(self, q: np.ndarray) -> bool:
        return bool(np.max(np.abs(q - self.trajectory.q[0])) > self.MOVED_RAD)

    def _anchor(self, stamp: float, q: np.ndarray) -> bool:
        """A trajectory sent to start on arrival: wait (up to the anchor window) for the arm to leave the start,
        then move the time origin by the measured latency. False while still waiting."""
        tau = stamp - self.t_start
        if self._moved(q):
            latency = tau - self._t_moved
            self.latency_s = max(0.0, latency)  # measured even when too late to move the origin by
            if 0.0 < latency <= self.anchor_window_s:
                self.t_start += latency
            self.anchored = True
            return True
        if tau > self._t_moved + self.anchor_window_s:
            self.anchored = True  # it has not started: the following error will tell
            return True
        return False

    def commanded(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.trajectory.sample(t - self.t_start)

    def update(self, stamp: float, q: np.ndarray, qd: np.ndarray) -> Verdict | None:
        if stamp < self.t_start:  # measured before the command was sent
            return None
        if not self.anchored and not self._anchor(stamp, q):
            return None
        if self.latency_s is None and self.anchor_window_s > 0.0 and self._moved(q):
            self.latency_s = max(0.0, stamp - self.t_start - self._t_moved)  # seen moving after the window
        tau = stamp - self.t_start
        duration = self.trajectory.duration
        self.progress = float(min(1.0, tau / duration)) if duration > 0 else 1.0
        q_cmd = self.trajectory.sample(tau)[0]
        err = np.abs(q - q_cmd)
        j = int(np.argmax(err))
        self.max_error_rad = max(self.max_error_rad, float(err[j]))
        if err[j] > self.tol.following_error_rad:
            return Verdict(False, f"following error {np.degrees(err[j]):.1f} deg on {JOINT_NAMES[j]} "
                                  f"(tolerance {np.degrees(self.tol.following_error_rad):.1f} deg)")
        if tau < duration:
            return None
        goal = self.trajectory.q[-1]
        off = np.abs(q - goal)
        if np.all(off <= self.tol.goal_tolerance_rad) and np.all(np.abs(qd) <= self.tol.stopped_velocity_rad_s):
            return Verdict(True)
        if tau > duration + self.tol.goal_time_tolerance_s:
            k = int(np.argmax(off))
            return Verdict(False, f"goal not reached: {JOINT_NAMES[k]} {off[k]:.4f} rad off after "
                                  f"{self.tol.goal_time_tolerance_s:.2f} s (tolerance {self.tol.goal_tolerance_rad} rad)")
        return None


def state_gap(stamps: list[float], stamp: float) -> float:
    """Time (s) between the two joint-state stamps around ``stamp`` in a sorted history; inf when the history
    does not cover it (the feedback a tracking check at ``stamp`` would rest on is missing)."""
    ts = np.asarray(stamps, float)
    if ts.size < 2 or stamp < ts[0] or stamp > ts[-1]:
        return float("inf")
    i = int(np.clip(np.searchsorted(ts, stamp), 1, ts.size - 1))
    return float(ts[i] - ts[i - 1])


def check_start(q0: np.ndarray, q: np.ndarray, tolerance_rad: float) -> None:
    """A trajectory must start where the arm is: ValueError naming the joint farthest off by more than
    ``tolerance_rad`` (nothing is sent to the arm)."""
    from planning.robot_model import JOINT_NAMES

    gap = np.abs(np.asarray(q0, float) - np.asarray(q, float))
    if np.max(gap) > tolerance_rad:
        j = int(np.argmax(gap))
        raise ValueError(f"trajectory.q[0]: starts {gap[j]:.3f} rad away from the current position of {JOINT_NAMES[j]}")
