"""The optional Kortex API arm backend against a fake of the API, and the tests it shares with the ROS 2 arm
adapter (the same Arm contract, the same trajectory tracker)."""

from __future__ import annotations

import contextlib
import math
import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytestmark = pytest.mark.serial  # real-time threads: alone, after the parallel part

from hardware.interfaces import HardwareError, MotionStatus  # noqa: E402
from hardware.ros2.config import ArmRosConfig, KortexApiConfig  # noqa: E402
from hardware.ros2.kortex import KortexApi, KortexArm, waypoint_samples  # noqa: E402
from planning.timing import ptp_trajectory  # noqa: E402
from tests.ros2_helpers import connected, ros_config, sim_nodes, wait_done, wait_until  # noqa: E402

ACTION_END, ACTION_ABORT = 1, 2


class _Repeated(list):
    def add(self):
        item = SimpleNamespace(name="", angular_waypoint=SimpleNamespace(angles=_Angles(), duration=0.0))
        self.append(item)
        return item


class _Angles(list):
    def extend(self, values) -> None:  # protobuf's repeated field API
        super().extend(values)


class FakeBasePb2:
    ACTION_END = ACTION_END
    ACTION_ABORT = ACTION_ABORT

    class WaypointList:
        def __init__(self) -> None:
            self.waypoints = _Repeated()
            self.duration = 0.0
            self.use_optimal_blending = False

    class NotificationOptions:
        pass


class FakeKortexArm:
    """Plays waypoint lists in real time (linear between waypoints), reports feedback in degrees."""

    def __init__(self, q0: np.ndarray, stall_at: float | None = None) -> None:
        self.q = np.array(q0, float)
        self.qd = np.zeros(7)
        self.active_state = 6  # SERVOING_LOW_LEVEL... anything but 4 (in fault)
        self.stall_at = stall_at
        self.callbacks = []
        self.stops = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.lock = threading.Lock()

    # BaseCyclicClient
    def RefreshFeedback(self):  # noqa: N802 - the API's name
        with self.lock:
            acts = [SimpleNamespace(position=math.degrees(v) % 360.0, velocity=math.degrees(w))
                    for v, w in zip(self.q, self.qd, strict=True)]
            return SimpleNamespace(actuators=acts, base=SimpleNamespace(active_state=self.active_state))

    # BaseClient
    def ValidateWaypointList(self, wl):  # noqa: N802
        return SimpleNamespace(trajectory_error_report=SimpleNamespace(trajectory_error_elements=[]))

    def OnNotificationActionTopic(self, cb, options):  # noqa: N802
        self.callbacks.append(cb)
        return len(self.callbacks)

    def ExecuteWaypointTrajectory(self, wl):  # noqa: N802
        targets = []
        for wp in wl.waypoints:
            deg = np.array(wp.angular_waypoint.angles, float)
            q = np.radians(deg)
            with self.lock:
                q = self.q + (q - self.q + np.pi) % (2 * np.pi) - np.pi if not targets else \
                    targets[-1][1] + (q - targets[-1][1] + np.pi) % (2 * np.pi) - np.pi
            targets.append((wp.angular_waypoint.duration, q))
        self._stop.clear()
        self._thread = threading.Thread(target=self._play, args=(targets,), daemon=True)
        self._thread.start()

    def _play(self, targets) -> None:
        # On one clock from the list's start, as the arm plays it: a late wake-up in this thread does not delay
        # the later waypoints (a per-waypoint clock drifted by the sleeps' overshoot: 8.4 deg behind under load).
        total = sum(d for d, _ in targets)
        elapsed = 0.0
        start = time.monotonic()
        for dur, q1 in targets:
            with self.lock:
                q0 = self.q.copy()
            t0 = start + elapsed
            while (s := (time.monotonic() - t0) / dur) < 1.0:
                if self._stop.is_set() or (self.stall_at is not None and (elapsed + s * dur) / total > self.stall_at):
                    with self.lock:
                        self.qd[:] = 0.0
                    self._notify(ACTION_ABORT)
                    return
                with self.lock:
                    self.q = q0 + s * (q1 - q0)
                    self.qd = (q1 - q0) / dur
                time.sleep(0.005)
            elapsed += dur
            with self.lock:
                self.q = q1.copy()
        with self.lock:
            self.qd[:] = 0.0
        self._notify(ACTION_END)

    def _notify(self, event) -> None:
        for cb in list(self.callbacks):
            cb(SimpleNamespace(action_event=event))

    def Stop(self):  # noqa: N802
        self.stops += 1
        self._stop.set()
        with self.lock:
            self.qd[:] = 0.0


def _kortex(robot, fake: FakeKortexArm) -> KortexArm:
    api = KortexApi(base=fake, base_cyclic=fake, Base_pb2=FakeBasePb2)
    arm = KortexArm(KortexApiConfig(feedback_hz=100.0, waypoint_dt_s=0.1), ArmRosConfig(), robot, api=api)
    arm.wait_ready(5.0)
    return arm


@contextlib.contextmanager
def arm_backend(kind: str, robot):
    """(arm, at_rest()) for either backend: ROS 2 against the simulated nodes, or Kortex against the fake."""
    if kind == "ros2":
        cfg = ros_config()
        with sim_nodes(cfg) as sim, connected(cfg, robot) as rr:
            yield rr.arm, lambda: float(np.max(np.abs(sim.arm.qd))) < 1e-6
    else:
        fake = FakeKortexArm(robot.named("fold"))
        arm = _kortex(robot, fake)
        try:
            yield arm, lambda: float(np.max(np.abs(fake.qd))) < 1e-6
        finally:
            arm.close()


@pytest.mark.parametrize("kind", ["ros2", "kortex"])
def test_both_backends_reach_the_goal_and_cancel_to_rest(kind, robot) -> None:
    with arm_backend(kind, robot) as (arm, at_rest):
        assert arm.health().ok
        assert np.allclose(arm.joint_state().q, robot.named("fold"), atol=1e-6)
        m = arm.execute(ptp_trajectory(robot, arm.joint_state().q, robot.named("detect")))
        with pytest.raises(HardwareError, match="another motion"):
            arm.execute(ptp_trajectory(robot, arm.joint_state().q, robot.named("fold")))
        assert wait_done(m) == MotionStatus.SUCCEEDED, m.error
        assert np.allclose(arm.joint_state().q, robot.named("detect"), atol=0.005)
        with pytest.raises(ValueError, match="starts"):
            arm.execute(ptp_trajectory(robot, robot.named("fold"), robot.named("home")))
        m = arm.execute(ptp_trajectory(robot, arm.joint_state().q, robot.named("fold")))
        assert wait_until(lambda: m.progress() > 0.3)
        m.cancel()
        assert wait_done(m, 5.0) == MotionStatus.CANCELLED
        assert wait_until(at_rest, 2.0)


def test_kortex_following_error_aborts_and_stops(robot) -> None:
    fake = FakeKortexArm(robot.named("fold"), stall_at=0.3)
    arm = _kortex(robot, fake)
    try:
        m = arm.execute(ptp_trajectory(robot, arm.joint_state().q, robot.named("detect")))
        assert wait_done(m, 5.0) == MotionStatus.ABORTED
        assert "following error" in m.error or "aborted" in m.error
        assert fake.stops >= 1 or "aborted the waypoint" in m.error
    finally:
        arm.close()


def test_kortex_fault_state_refuses_motion(robot) -> None:
    fake = FakeKortexArm(robot.named("fold"))
    arm = _kortex(robot, fake)
    try:
        fake.active_state = 4  # ARMSTATE_IN_FAULT
        assert wait_until(lambda: arm.health().fault is not None, 2.0)
        with pytest.raises(HardwareError, match="fault"):
            arm.execute(ptp_trajectory(robot, arm.joint_state().q, robot.named("detect")))
    finally:
        arm.close()


def test_waypoints_cover_the_trajectory(robot) -> None:
    traj = ptp_trajectory(robot, robot.named("fold"), robot.named("detect"))
    wps = waypoint_samples(traj, 0.1)
    assert sum(d for d, _ in wps) == pytest.approx(traj.duration)
    assert min(d for d, _ in wps) >= 0.01
    assert np.allclose(wps[-1][1], traj.q[-1])
