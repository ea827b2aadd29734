"""The Gen3 through Kinova's Kortex API (``kortex_api``), without ROS: an optional arm backend.

``kortex_api`` is Kinova's wheel, not on PyPI; it is imported only when this backend is used, and a clear
message says how to install it when it is missing. A trajectory becomes an angular ``WaypointList`` (one
waypoint every ``waypoint_dt_s``, angles in degrees, each with its duration), validated with
``ValidateWaypointList`` and run with ``ExecuteWaypointTrajectory``; ``BaseCyclic.RefreshFeedback`` is polled
at ``feedback_hz`` and fed to the same ``TrajectoryTracker`` as the ROS adapter (following error, goal within
tolerance). Stops use ``Base.Stop()``, the arm's own smooth deceleration (a ruckig stop would need the 1 kHz
low-level servoing Kinova advises against from Python). The action notifications (ACTION_END / ACTION_ABORT)
end the motion too.
"""

from __future__ import annotations

import collections
import logging
import math
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from hardware.interfaces import Arm, ArmHealth, HardwareError, JointState, Motion, MotionStatus
from hardware.ros2.config import GEN3_JOINTS, ArmRosConfig, KortexApiConfig
from hardware.ros2.convert import unwrap_near, wrap_pi
from hardware.ros2.tracking import Tolerances, TrajectoryTracker, check_start, state_gap
from planning.robot_model import JOINT_NAMES, RobotModel
from planning.types import JointTrajectory

log = logging.getLogger(__name__)

ARMSTATE_IN_FAULT = 4  # Common.ArmState
INSTALL_HINT = (
    "kortex_api is not installed. It is Kinova's Python wheel and is not on PyPI: download "
    "kortex_api-2.6.0.post3-py3-none-any.whl from Kinova's artifactory "
    "(https://artifactory.kinovaapps.com/artifactory/generic-public/kortex/API/2.6.0/), then on Python >= 3.10 run "
    "`pip install protobuf==3.20 deprecated==1.2.7` and `pip install kortex_api-2.6.0.post3-py3-none-any.whl "
    "--no-deps`. Or use ros2.arm.backend: ros2_control (ros2_kortex).")


@dataclass
class KortexApi:
    """The pieces of the Kortex API this backend uses (the real ones from ``connect_kortex``, or fakes)."""

    base: Any  # BaseClient
    base_cyclic: Any  # BaseCyclicClient
    Base_pb2: Any  # kortex_api.autogen.messages.Base_pb2
    close: Any = None  # callable closing the session and the transport


def connect_kortex(cfg: KortexApiConfig) -> KortexApi:
    """Open a TCP session to the arm (Kinova's ``utilities.py`` pattern). HardwareError when kortex_api is
    missing or the arm does not answer."""
    try:
        from kortex_api.autogen.client_stubs.BaseClientRpc import BaseClient
        from kortex_api.autogen.client_stubs.BaseCyclicClientRpc import BaseCyclicClient
        from kortex_api.autogen.messages import Base_pb2, Session_pb2
        from kortex_api.RouterClient import RouterClient, RouterClientSendOptions
        from kortex_api.SessionManager import SessionManager
        from kortex_api.TCPTransport import TCPTransport
    except ImportError as e:
        raise HardwareError(f"{INSTALL_HINT} ({e})") from None
    transport = TCPTransport()
    router = RouterClient(transport, RouterClient.basicErrorCallback)
    try:
        transport.connect(cfg.ip, cfg.port)
        info = Session_pb2.CreateSessionInfo()
        info.username, info.password = cfg.username, cfg.password
        info.session_inactivity_timeout = cfg.session_timeout_ms
        info.connection_inactivity_timeout = cfg.connection_timeout_ms
        session = SessionManager(router)
        session.CreateSession(info)
    except Exception as e:  # noqa: BLE001 - the API raises its own KServerException and socket errors
        raise HardwareError(f"no Kortex session with {cfg.ip}:{cfg.port}: {e}") from None

    def close() -> None:
        try:
            session.CloseSession(RouterClientSendOptions(timeout_ms=1000))
        finally:
            transport.disconnect()

    return KortexApi(BaseClient(router), BaseCyclicClient(router), Base_pb2, close)


def waypoint_samples(traj: JointTrajectory, dt: float) -> list[tuple[float, np.ndarray]]:
    """(duration from the previous waypoint, q) every ``dt`` along the trajectory, ending on its last sample."""
    times = np.arange(dt, traj.duration, dt)
    times = np.append(times, traj.duration) if traj.duration > 0 else times
    out, prev = [], 0.0
    for t in times:
        out.append((max(0.01, float(t - prev)), traj.sample(float(t))[0]))  # Kinova's minimum waypoint duration
        prev = float(t)
    return out


class KortexMotion(Motion):
    def __init__(self, arm: KortexArm, trajectory: JointTrajectory, t_start: float) -> None:
        self._arm = arm
        self.trajectory = trajectory
        self.tracker = TrajectoryTracker(trajectory, t_start, arm.tolerances)
        self._status = MotionStatus.RUNNING
        self._error: str | None = None
        self._final = MotionStatus.CANCELLED
        self.handle = None

    def status(self) -> MotionStatus:
        with self._arm.lock:
            return self._status

    def cancel(self) -> None:
        self._arm._stop_motion(self, MotionStatus.CANCELLED, None)

    @property
    def error(self) -> str | None:
        with self._arm.lock:
            return self._error

    def progress(self) -> float:
        with self._arm.lock:
            return 1.0 if self._status == MotionStatus.SUCCEEDED else self.tracker.progress


class KortexArm(Arm):
    """The Arm interface on the Kortex API; ``api`` injects the clients (tests use a fake)."""

    def __init__(self, kcfg: KortexApiConfig | None = None, acfg: ArmRosConfig | None = None,
                 robot: RobotModel | None = None, clock=None, api: KortexApi | None = None) -> None:
        self.kcfg = kcfg or KortexApiConfig()
        self.cfg = acfg or ArmRosConfig()
        self.robot = robot or RobotModel()
        self.clock = clock or _MonotonicClock()
        self.tolerances = Tolerances.from_config(self.cfg)
        self.api = api or connect_kortex(self.kcfg)
        self.pb = self.api.Base_pb2
        self.lock = threading.RLock()
        self._wrap_mask = np.array([n in self.cfg.wrapped_joints for n in GEN3_JOINTS])
        self._q: np.ndarray | None = None
        self._qd = np.zeros(7)
        self._stamp = -np.inf
        self._fault: str | None = None
        self._history: collections.deque = collections.deque(maxlen=300)
        self.motion: KortexMotion | None = None
        self.joint_state_count = 0
        self._running = True
        if hasattr(self.clock, "on_rebase"):
            self.clock.on_rebase(self.rebase)
        self._thread = threading.Thread(target=self._poll_loop, name="kortex-feedback", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ feedback
    def _poll_loop(self) -> None:
        period = 1.0 / self.kcfg.feedback_hz
        while self._running:
            t0 = time.monotonic()
            try:
                fb = self.api.base_cyclic.RefreshFeedback()
                self._on_feedback(fb)
            except Exception as e:  # noqa: BLE001 - a lost connection: the arm is in fault
                with self.lock:
                    if self._fault is None:
                        log.error("kortex: feedback failed: %s", e)
                    self._fault = f"no feedback: {e}"
                    m = self.motion
                    if m is not None and not m._status.done:
                        m._status, m._error = MotionStatus.ABORTED, self._fault
            time.sleep(max(0.0, period - (time.monotonic() - t0)))

    def _on_feedback(self, fb) -> None:
        q_raw = wrap_pi(np.radians([a.position for a in fb.actuators][:7]))
        qd = np.radians([a.velocity for a in fb.actuators][:7])
        stamp = self.clock.now()
        with self.lock:
            ref = self._q if self._q is not None else self.robot.named("fold")
            q = unwrap_near(q_raw, ref, self._wrap_mask)
            self._q, self._qd, self._stamp = q, qd, stamp
            self._history.append((stamp, q))
            self.joint_state_count += 1
            in_fault = int(getattr(fb.base, "active_state", 0)) == ARMSTATE_IN_FAULT
            self._fault = "arm in fault (Kortex ARMSTATE_IN_FAULT)" if in_fault else None
            m = self.motion
            if m is None or m._status.done:
                return
            if in_fault:
                m._status, m._error = MotionStatus.ABORTED, self._fault
                return
            if m._status == MotionStatus.RUNNING:
                v = m.tracker.update(stamp, q, qd)
                if v is not None and v.succeeded:
                    m._status = MotionStatus.SUCCEEDED
                elif v is not None:
                    log.warning("kortex: motion aborted: %s", v.reason)
                    self._stop_motion(m, MotionStatus.ABORTED, v.reason)
            elif m._status == MotionStatus.STOPPING and np.all(np.abs(qd) <= self.cfg.stopped_velocity_rad_s):
                m._status = m._final

    def _on_action(self, motion: KortexMotion, notification) -> None:
        event = notification.action_event
        with self.lock:
            if motion._status.done:
                return
            if event == self.pb.ACTION_ABORT and motion._status == MotionStatus.RUNNING:  # not our own Stop()
                motion._final = MotionStatus.ABORTED
                motion._error = motion._error or "the arm aborted the waypoint trajectory"
                motion._status = MotionStatus.STOPPING
            elif event == self.pb.ACTION_END and motion._status == MotionStatus.RUNNING:
                pass  # the tracker decides: within the goal tolerance and at rest

    def rebase(self, delta: float) -> None:
        with self.lock:
            self._stamp -= delta
            self._history = collections.deque(((t - delta, q) for t, q in self._history), maxlen=self._history.maxlen)
            if self.motion is not None:
                self.motion.tracker.t_start -= delta

    # ------------------------------------------------------------------ helpers
    def _stop_motion(self, m: KortexMotion, final: MotionStatus, reason: str | None) -> None:
        with self.lock:
            if m._status != MotionStatus.RUNNING:
                return
            m._final = final
            if reason is not None:
                m._error = reason
            m._status = MotionStatus.STOPPING
        try:
            self.api.base.Stop()
        except Exception as e:  # noqa: BLE001
            log.error("kortex: Stop failed: %s", e)

    def _waypoints(self, traj: JointTrajectory):
        wl = self.pb.WaypointList()
        wl.duration = 0.0
        wl.use_optimal_blending = False
        for k, (dt, q) in enumerate(waypoint_samples(traj, self.kcfg.waypoint_dt_s)):
            wp = wl.waypoints.add()
            wp.name = f"vineprune_{k}"
            wp.angular_waypoint.angles.extend([float(math.degrees(v) % 360.0) for v in q])
            wp.angular_waypoint.duration = dt
        return wl

    # ------------------------------------------------------------------ Arm
    def wait_ready(self, timeout_s: float | None = None) -> None:
        deadline = time.monotonic() + (timeout_s or self.cfg.ready_timeout_s)
        while time.monotonic() < deadline:
            with self.lock:
                if self._q is not None:
                    return
            time.sleep(0.01)
        raise HardwareError(f"no feedback from the arm at {self.kcfg.ip}")

    def joint_state(self) -> JointState:
        with self.lock:
            if self._q is None:
                raise HardwareError("no feedback from the arm yet")
            return JointState(self._stamp, self._q.copy(), self._qd.copy())

    def q_at(self, stamp: float) -> np.ndarray | None:
        with self.lock:
            hist = list(self._history)
        if len(hist) < 2 or stamp < hist[0][0] or stamp > hist[-1][0]:
            return None
        ts = np.array([h[0] for h in hist])
        i = int(np.clip(np.searchsorted(ts, stamp), 1, len(ts) - 1))
        (t0, q0), (t1, q1) = hist[i - 1], hist[i]
        s = 0.0 if t1 <= t0 else (stamp - t0) / (t1 - t0)
        return (1.0 - s) * q0 + s * q1

    def latest_stamp(self) -> float:
        with self.lock:
            return self._stamp

    def state_gap_at(self, stamp: float) -> float:
        """Time between the joint states around ``stamp`` (inf when not covered)."""
        with self.lock:
            stamps = [h[0] for h in self._history]
        return state_gap(stamps, stamp)

    def health(self) -> ArmHealth:
        with self.lock:
            if self._q is None:
                return ArmHealth(False, "no feedback yet")
            return ArmHealth(False, self._fault)

    def execute(self, trajectory: JointTrajectory) -> Motion:
        if not isinstance(trajectory, JointTrajectory):
            raise ValueError(f"trajectory: expected a JointTrajectory, got {type(trajectory).__name__}")
        if tuple(trajectory.joint_names) != JOINT_NAMES:
            raise ValueError(f"trajectory.joint_names: expected {JOINT_NAMES}")
        with self.lock:
            h = self.health()
            if h.fault:
                raise HardwareError(f"arm fault: {h.fault}")
            if self.motion is not None and not self.motion._status.done:
                raise HardwareError("another motion is still running; cancel it first")
            assert self._q is not None  # health() has a fault without feedback
            check_start(trajectory.q[0], self._q, self.cfg.start_tolerance_rad)
        m = KortexMotion(self, trajectory, self.clock.now())
        if trajectory.duration <= 0.0:
            m._status = MotionStatus.SUCCEEDED
            return m
        wl = self._waypoints(trajectory)
        report = self.api.base.ValidateWaypointList(wl)
        errors = list(report.trajectory_error_report.trajectory_error_elements)
        if errors:
            raise ValueError(f"trajectory: the arm refuses the waypoints ({len(errors)} errors, first: {errors[0]})")
        m.handle = self.api.base.OnNotificationActionTopic(lambda n: self._on_action(m, n), self.pb.NotificationOptions())
        with self.lock:
            self.motion = m
            m.tracker.t_start = self.clock.now()
        self.api.base.ExecuteWaypointTrajectory(wl)
        return m

    def stop(self) -> None:
        with self.lock:
            m = self.motion
        if m is not None and m.status() == MotionStatus.RUNNING:
            self._stop_motion(m, MotionStatus.CANCELLED, None)
        else:
            try:
                self.api.base.Stop()
            except Exception as e:  # noqa: BLE001
                log.error("kortex: Stop failed: %s", e)

    def close(self) -> None:
        self._running = False
        self._thread.join(timeout=2.0)
        if self.api.close is not None:
            self.api.close()


class _MonotonicClock:
    def __init__(self) -> None:
        self._t0 = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self._t0
