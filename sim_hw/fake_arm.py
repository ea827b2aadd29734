"""The kinematic fake Gen3: follows timed trajectories on the simulated clock and referees them.

It records, never silently accepts, every position, velocity or acceleration limit violation and every
collision of the arm with the vine, the trellis, the platform or the ground. A motion cancelled or aborted part-way
slows down to rest on its own path (``PathStop``: the trajectory time-scaled to a stop within the acceleration limits),
so the arm goes nowhere the validated plan did not; an arm still moving with no motion under way stops with ruckig
(``planning.timing.ruckig_stop``: within the velocity and acceleration limits). The e-stop halts at once.
"""

from __future__ import annotations

import itertools
import logging
from collections import deque
from dataclasses import dataclass

import numpy as np
from ruckig import Trajectory

from hardware.interfaces import Arm, ArmHealth, HardwareError, JointState, Motion, MotionStatus
from planning.robot_model import JOINT_NAMES, RobotModel
from planning.timing import ruckig_stop
from planning.types import JointTrajectory
from sim_hw.clock import SimClock
from sim_hw.config import FakeArmConfig
from sim_hw.faults import FaultPlan
from sim_hw.world import SimWorld

log = logging.getLogger(__name__)
_motion_ids = itertools.count(1)


@dataclass
class LimitViolation:
    stamp: float
    motion: int
    joint: str
    kind: str  # position / velocity / acceleration
    value: float
    limit: float

    def to_json(self) -> dict:
        return {"stamp": round(self.stamp, 4), "motion": self.motion, "joint": self.joint, "kind": self.kind,
                "value": round(self.value, 5), "limit": round(self.limit, 5)}


class FakeMotion(Motion):
    def __init__(self, trajectory: JointTrajectory, t0: float, abort_at: float | None) -> None:
        self.id = next(_motion_ids)
        self.trajectory = trajectory
        self.t0 = t0
        self.abort_at = abort_at  # robot time at which an injected abort starts, or None
        self._status = MotionStatus.RUNNING
        self._error: str | None = None
        self._progress = 0.0
        self._cancel_requested = False
        self._final: MotionStatus | None = None

    def status(self) -> MotionStatus:
        return self._status

    def cancel(self) -> None:
        if self._status == MotionStatus.RUNNING:
            self._cancel_requested = True

    @property
    def error(self) -> str | None:
        return self._error

    def progress(self) -> float:
        return self._progress


@dataclass
class PathStop:
    """A stop along the trajectory being executed, from its time ``s0`` (robot time ``t0``): the rate r = ds/dt of its
    time falls from 1 to 0 over ``duration`` s (r = 1 - 3u^2 + 2u^3, u = t / duration; smooth at both ends), so the
    arm slows down on the path the planner validated, ending ``duration`` / 2 s of trajectory time further on (or at
    its end, where it is at rest anyway). A joint-wise stop (ruckig) from a time-optimal trajectory's acceleration
    runs on along the tangent, off a curved path by centimetres at the blades: into the wood beside an approach."""

    trajectory: JointTrajectory
    s0: float
    t0: float
    duration: float

    @classmethod
    def plan(cls, trajectory: JointTrajectory, s0: float, t0: float, amax: np.ndarray) -> PathStop:
        """The shortest stop (in steps of 1.5 x) whose accelerations, sampled, stay within ``amax``."""
        _, qd, _ = trajectory.sample(s0)
        duration = max(0.05, 2.5 * float(np.max(np.abs(qd) / amax)))
        for _ in range(12):
            stop = cls(trajectory, s0, t0, duration)
            if all(np.all(np.abs(stop.at(t0 + duration * u)[2]) <= amax * 1.001) for u in np.linspace(0.0, 1.0, 41)):
                return stop
            duration *= 1.5
        return stop

    def at(self, now: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
        """(q, qd, qdd, done) at robot time ``now``."""
        u = float(np.clip((now - self.t0) / self.duration, 0.0, 1.0))
        r = 1.0 - 3.0 * u * u + 2.0 * u ** 3
        r_dot = (-6.0 * u + 6.0 * u * u) / self.duration
        s = self.s0 + self.duration * (u - u ** 3 + u ** 4 / 2.0)
        q, qd, qdd = self.trajectory.sample(s)
        if s >= self.trajectory.duration:
            qd, qdd = np.zeros_like(qd), np.zeros_like(qdd)
        return q, qd * r, qdd * r * r + qd * r_dot, u >= 1.0


class FakeArm(Arm):
    def __init__(self, robot: RobotModel, world: SimWorld, clock: SimClock, faults: FaultPlan | None = None,
                 cfg: FakeArmConfig | None = None, q0: np.ndarray | None = None) -> None:
        self.robot = robot
        self.world = world
        self.clock = clock
        self.faults = faults or FaultPlan()
        self.cfg = cfg or FakeArmConfig()
        self.q = robot.named("fold") if q0 is None else robot.check_q(q0, "q0").copy()
        self.qd = np.zeros(7)
        self.qdd = np.zeros(7)
        self.motion: FakeMotion | None = None
        self.motions: list[FakeMotion] = []
        self.violations: list[LimitViolation] = []
        self._violation_keys: dict[tuple[int, str, str], LimitViolation] = {}
        self._estop = False
        self._estop_clears_at: float | None = None  # robot time an injected e-stop is cleared (``clear=``)
        self._stale: JointState | None = None  # the joint state a ``joint_states_stale`` fault freezes, until:
        self._stale_until = 0.0
        self._fault: str | None = None
        self._stop_traj: Trajectory | None = None
        self._stop_t0 = 0.0
        self._path_stop: PathStop | None = None
        self._last_check = -np.inf
        # where the arm was over the last seconds (robot time, q): a late camera frame shows the scene from there
        self._history: deque[tuple[float, np.ndarray]] = deque(maxlen=max(2, int(round(3.0 / clock.step_s))))
        self._history.append((clock.now(), self.q.copy()))
        clock.add_stepper(self._step)

    # ------------------------------------------------------------------ Arm
    def joint_state(self) -> JointState:
        """The measured state; while a ``joint_states_stale`` fault lasts, the last one before it (its old stamp)."""
        if self._stale is not None:
            if self.clock.now() < self._stale_until - 1e-9:
                return self._stale
            self._stale = None
        return JointState(self.clock.now(), self.q.copy(), self.qd.copy())

    def q_at(self, stamp: float) -> np.ndarray:
        """Where the arm was at robot time ``stamp``: linear between the simulated steps of the last 3 s (the oldest
        kept before them, the current one after the last step)."""
        if stamp >= self._history[-1][0]:
            return self.q.copy()
        times = np.array([t for t, _ in self._history])
        i = int(np.searchsorted(times, stamp))
        if i == 0:
            return self._history[0][1].copy()
        (t0, q0), (t1, q1) = self._history[i - 1], self._history[i]
        u = (stamp - t0) / max(t1 - t0, 1e-12)
        return q0 + u * (q1 - q0)

    def health(self) -> ArmHealth:
        """E-stop and fault; joint states stale beyond ``joint_state_timeout_s`` are a fault while they last."""
        if not self._estop and self._fault is None and self._stale is not None:
            silent = self.clock.now() - self._stale.stamp
            if silent > self.cfg.joint_state_timeout_s and self.clock.now() < self._stale_until - 1e-9:
                return ArmHealth(False, f"joint states lost ({silent:.2f} s)")
        return ArmHealth(self._estop, self._fault)

    def execute(self, trajectory: JointTrajectory) -> Motion:
        if not isinstance(trajectory, JointTrajectory):
            raise ValueError(f"trajectory: expected a JointTrajectory, got {type(trajectory).__name__}")
        if tuple(trajectory.joint_names) != JOINT_NAMES:
            raise ValueError(f"trajectory.joint_names: expected {JOINT_NAMES}")
        gap = np.abs(trajectory.q[0] - self.q)
        if np.max(gap) > 0.02:
            j = int(np.argmax(gap))
            raise ValueError(
                f"trajectory.q[0]: starts {gap[j]:.3f} rad away from the current position of {JOINT_NAMES[j]}"
            )
        if self._estop:
            raise HardwareError("arm is e-stopped: no motion accepted")
        if self._fault:
            raise HardwareError(f"arm fault: {self._fault}")
        if self.motion is not None and not self.motion.status().done:
            raise HardwareError("another motion is still running; cancel it first")
        now = self.clock.now()
        spec = self.faults.opportunity("exec_abort", now, toward_cut=self.world.near_vine(trajectory.q[-1]))
        abort_at = None if spec is None else now + spec.at * trajectory.duration
        m = FakeMotion(trajectory, now, abort_at)
        self.motion = m
        self.motions.append(m)
        if trajectory.duration <= 0.0:
            m._status = MotionStatus.SUCCEEDED
            m._progress = 1.0
        return m

    def stop(self) -> None:
        if self.motion is not None and self.motion.status() == MotionStatus.RUNNING:
            self.motion._cancel_requested = True
        elif (self.motion is None or self.motion.status().done) and np.any(np.abs(self.qd) > 1e-9):
            self._begin_stop(self.clock.now())

    # ------------------------------------------------------------------ simulation
    def _begin_stop(self, now: float) -> None:
        """The controller's stop from the state now (``planning.timing.ruckig_stop``: within the velocity and
        acceleration limits)."""
        try:
            self._stop_traj = ruckig_stop(self.robot, self.q, self.qd, self.qdd)
        except RuntimeError as e:  # pragma: no cover - ruckig always finds a stop
            log.error("%s; halting", e)
            self.qd[:] = 0.0
            self._stop_traj = None
            return
        self._stop_t0 = now

    def _record_limits(self, stamp: float, motion: int, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> None:
        tol = self.cfg.limit_tolerance
        r = self.robot
        checks = (
            ("position", np.maximum(r.lower - q, q - r.upper), np.where(q > r.upper, r.upper, r.lower), q, 1e-6),
            ("velocity", np.abs(qd) - r.vmax * (1 + tol), r.vmax, np.abs(qd), 0.0),
            ("acceleration", np.abs(qdd) - r.amax * (1 + tol), r.amax, np.abs(qdd), 0.0),
        )
        for kind, excess, limit, value, eps in checks:
            for j in np.flatnonzero(excess > eps):
                key = (motion, JOINT_NAMES[j], kind)
                prev = self._violation_keys.get(key)
                if prev is None:
                    v = LimitViolation(stamp, motion, JOINT_NAMES[j], kind, float(value[j]), float(limit[j]))
                    self._violation_keys[key] = v
                    self.violations.append(v)
                    log.warning("limit violation: %s %s %.4f (limit %.4f) in motion %d", JOINT_NAMES[j], kind,
                                float(value[j]), float(limit[j]), motion)
                elif abs(float(value[j])) > abs(prev.value):
                    prev.value = float(value[j])

    def clear_estop(self) -> None:
        """The operator's reset: the e-stop is released and the arm accepts motion again (it stays where it halted)."""
        if self._estop:
            self._estop = False
            self._estop_clears_at = None
            log.info("e-stop cleared at t=%.2f", self.clock.now())

    def _timed_faults(self, now: float) -> bool:
        """The timed faults' turn: joint states going stale, the e-stop tripping (the arm halts at once) or clearing.
        True while the arm is e-stopped (it then does nothing else this step)."""
        if self._stale is None and (stale := self.faults.due("joint_states_stale", now)) is not None:
            self._stale = JointState(now, self.q.copy(), self.qd.copy())
            self._stale_until = now + stale.duration
        if self._estop and self._estop_clears_at is not None and now >= self._estop_clears_at - 1e-9:
            self.clear_estop()
            return True
        spec = None if self._estop else self.faults.estop_due(now)
        if spec is not None:
            self._estop = True
            self._estop_clears_at = None if spec.clear is None else now + spec.clear
            self.qd[:] = 0.0
            self.qdd[:] = 0.0
            self._stop_traj = None
            self._path_stop = None
            if self.motion is not None and not self.motion.status().done:
                self.motion._status = MotionStatus.ABORTED
                self.motion._error = "estop"
        return self._estop or spec is not None

    def _step(self, now: float) -> None:
        if self._timed_faults(now):
            return
        m = self.motion
        motion_id = m.id if m is not None else 0
        if self._path_stop is not None and m is not None:
            q, qd, qdd, done = self._path_stop.at(now)
            self._record_limits(now, m.id, q, qd, qdd)
            self.q, self.qd, self.qdd = q, qd, qdd
            if done:
                self.qd[:] = 0.0
                self.qdd[:] = 0.0
                self._path_stop = None
                if m.status() == MotionStatus.STOPPING:
                    m._status = m._final or MotionStatus.CANCELLED
        elif self._stop_traj is not None:
            tau = now - self._stop_t0
            pos, vel, acc = self._stop_traj.at_time(min(tau, self._stop_traj.duration))
            self.q, self.qd, self.qdd = np.array(pos), np.array(vel), np.array(acc)
            self._record_limits(now, motion_id, self.q, self.qd, self.qdd)  # the referee judges the stop too
            if tau >= self._stop_traj.duration:
                self.qd[:] = 0.0
                self.qdd[:] = 0.0
                self._stop_traj = None
                if m is not None and m.status() == MotionStatus.STOPPING:
                    m._status = m._final or MotionStatus.CANCELLED
        elif m is not None and m.status() == MotionStatus.RUNNING:
            if m._cancel_requested or (m.abort_at is not None and now >= m.abort_at):
                aborted = not m._cancel_requested
                m._final = MotionStatus.ABORTED if aborted else MotionStatus.CANCELLED
                m._error = "injected abort" if aborted else None
                m._status = MotionStatus.STOPPING
                self._path_stop = PathStop.plan(m.trajectory, min(now - m.t0, m.trajectory.duration), now,
                                                self.robot.amax)
            else:
                tau = now - m.t0
                q, qd, qdd = m.trajectory.sample(tau)
                # The acceleration the arm really sees includes velocity jumps between steps (a trajectory
                # that starts or ends moving, or is discontinuous), not only the spline's own.
                fd = (qd - self.qd) / self.clock.step_s
                acc = np.where(np.abs(fd) > np.abs(qdd), fd, qdd)
                done = tau >= m.trajectory.duration
                if done:  # the controller holds the final position: any remaining velocity stops at once
                    acc = np.where(np.abs(qd / self.clock.step_s) > np.abs(acc), -qd / self.clock.step_s, acc)
                self._record_limits(now, m.id, q, qd, acc)
                self.q, self.qd, self.qdd = q, qd, qdd
                m._progress = float(min(1.0, tau / max(m.trajectory.duration, 1e-9)))
                if done:
                    self.qd[:] = 0.0
                    self.qdd[:] = 0.0
                    m._status = MotionStatus.SUCCEEDED
        else:
            self._history.append((now, self.q.copy()))
            return  # at rest: nothing moves, nothing new can collide
        self._history.append((now, self.q.copy()))
        if now - self._last_check >= self.cfg.collision_check_s - 1e-9:
            self._last_check = now
            for ev in self.world.check_collisions(self.q, now, motion_id, self.qd):
                log.warning("collision: %s with %s at t=%.2f", ev.body, ev.obstacle, now)
