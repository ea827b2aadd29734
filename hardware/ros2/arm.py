"""The Gen3 through ros2_kortex: trajectories to the joint trajectory controller, progress from /joint_states.

- ``execute`` sends the whole trajectory (positions, velocities, accelerations of every 10 ms sample) on
  ``/joint_trajectory_controller/joint_trajectory`` (or as a FollowJointTrajectory goal where control_msgs
  imports), stamped with its start so the controller drops the part that latency made past.
- Each joint state is compared with the command at its stamp: a joint lagging by more than the following
  error (Kinova's default 5 deg) aborts the motion; the goal counts as reached once every joint is within the
  goal tolerance and at rest. Joint states that stop arriving abort the motion too and put the arm in fault.
- Stops are smooth: a ruckig trajectory from the commanded state (cancel) or the measured one (abort) to rest
  replaces the running trajectory in the controller. An e-stop aborts at once (the arm has halted).
- ros2_kortex reports continuous joints wrapped to [-pi, pi]; they are unwrapped continuously, starting from
  the representative nearest the fold pose, so the model's +-2 pi range is kept.
"""

from __future__ import annotations

import collections
import importlib
import logging
import threading
import time

import numpy as np

from hardware.interfaces import Arm, ArmHealth, HardwareError, JointState, Motion, MotionStatus
from hardware.ros2.clock import LockstepClock, RosClock
from hardware.ros2.config import GEN3_JOINTS, ArmRosConfig
from hardware.ros2.convert import BadMessage, decode_joint_state, s_to_stamp, trajectory_to_msg, unwrap_near
from hardware.ros2.runtime import RosRuntime, qos
from hardware.ros2.tracking import Tolerances, TrajectoryTracker, check_start, state_gap
from hardware.ros2.validation import DropCounter
from planning.robot_model import JOINT_NAMES, RobotModel
from planning.timing import smooth_stop
from planning.types import JointTrajectory

log = logging.getLogger(__name__)

# Joint states stamped this much before now are refused as stale (a clock out of step, a replayed bag); a queue
# this process was too busy to empty for a moment stays well under it.
STALE_AFTER_S = 2.0


class RosMotion(Motion):
    """One trajectory on the controller; its fate is decided on the executor thread as joint states come."""

    def __init__(self, arm: RosArm, trajectory: JointTrajectory, t_start: float, anchor_window_s: float = 0.0) -> None:
        self._arm = arm
        self.trajectory = trajectory
        self.sent_s = t_start  # robot time the command went out
        self.tracker = TrajectoryTracker(trajectory, t_start, arm.tolerances, anchor_window_s)
        self._status = MotionStatus.RUNNING
        self._error: str | None = None
        self._final = MotionStatus.CANCELLED
        self.stop_end: float | None = None
        self.stop_trajectory: JointTrajectory | None = None
        self.first_motion_s: float | None = None  # robot time the joint states first showed the arm moving

    @property
    def t_start(self) -> float:
        """Robot time of the trajectory's time 0 (the send time, moved by the measured latency when the
        trajectory started on arrival)."""
        return self.tracker.t_start

    @property
    def latency_s(self) -> float | None:
        """Command to motion: the measured latency of a trajectory started on arrival."""
        return self.tracker.latency_s

    def status(self) -> MotionStatus:
        with self._arm.lock:
            return self._status

    def cancel(self) -> None:
        self._arm._cancel(self)

    @property
    def error(self) -> str | None:
        with self._arm.lock:
            return self._error

    def progress(self) -> float:
        with self._arm.lock:
            return 1.0 if self._status == MotionStatus.SUCCEEDED else self.tracker.progress

    # called with the arm's lock held
    def _finish(self, status: MotionStatus, error: str | None = None) -> None:
        self._status = status
        if error is not None:
            self._error = error
        if status == MotionStatus.SUCCEEDED:
            self.tracker.progress = 1.0


class _TopicTransport:
    """Fire-and-forget: trajectory_msgs/JointTrajectory on the controller's topic."""

    name = "topic"

    def __init__(self, node, cfg: ArmRosConfig) -> None:
        from trajectory_msgs.msg import JointTrajectory as JointTrajectoryMsg

        self.pub = node.create_publisher(JointTrajectoryMsg, cfg.trajectory_topic, qos(depth=5))

    def send(self, msg, on_error) -> None:
        self.pub.publish(msg)

    def connected(self) -> bool:
        return self.pub.get_subscription_count() > 0


class _ActionTransport:
    """control_msgs/action/FollowJointTrajectory (a full ROS 2 install has control_msgs; the PyPI wheels do not).
    A new goal preempts the running one, as the controller's preemption policy says; a goal the controller
    rejects or aborts aborts the motion with its error string."""

    name = "action"

    def __init__(self, node, cfg: ArmRosConfig, action_type) -> None:
        from rclpy.action import ActionClient

        from hardware.ros2.convert import s_to_duration

        self.cfg = cfg
        self.action_type = action_type
        self.client = ActionClient(node, action_type, cfg.action_name)
        self._goal_tolerance = s_to_duration(cfg.goal_time_tolerance_s)

    def send(self, msg, on_error) -> None:
        goal = self.action_type.Goal()
        goal.trajectory = msg
        goal.goal_time_tolerance = self._goal_tolerance
        fut = self.client.send_goal_async(goal)

        def accepted(f) -> None:
            handle = f.result()
            if handle is None or not handle.accepted:
                on_error("the controller rejected the goal")
                return
            handle.get_result_async().add_done_callback(done)

        def done(f) -> None:
            res = f.result()
            code = getattr(res.result, "error_code", 0) if res is not None else 0
            if code not in (0, None):
                on_error(f"controller error {code}: {getattr(res.result, 'error_string', '')}".strip())

        fut.add_done_callback(accepted)

    def connected(self) -> bool:
        return self.client.server_is_ready()


def _load_msg_type(name: str):
    pkg, kind, cls = name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), cls)


def action_type_or_none():
    """control_msgs' FollowJointTrajectory when importable (a full ROS 2 install), else None."""
    try:
        from control_msgs.action import FollowJointTrajectory
    except ImportError:
        return None
    return FollowJointTrajectory


class RosArm(Arm):
    def __init__(self, runtime: RosRuntime, cfg: ArmRosConfig | None = None, robot: RobotModel | None = None,
                 clock: RosClock | LockstepClock | None = None) -> None:
        from sensor_msgs.msg import JointState as JointStateMsg
        from std_msgs.msg import Bool

        self.cfg = cfg or ArmRosConfig()
        self.robot = robot or RobotModel()
        self.node = runtime.node
        self.clock = clock or RosClock(self.node)
        self.tolerances = Tolerances.from_config(self.cfg)
        self.lock = threading.RLock()
        self.drops = DropCounter("joint_states", log)
        self._names = tuple(self.cfg.joint_names)
        self._wrap_mask = np.array([n in self.cfg.wrapped_joints for n in GEN3_JOINTS])
        self._reference = self.robot.named("fold")
        self._q: np.ndarray | None = None
        self._qd = np.zeros(7)
        self._stamp = -np.inf
        self._rx: float | None = None  # monotonic receipt time of the last joint state
        self._history: collections.deque = collections.deque(maxlen=600)  # (stamp, q): 6 s at 100 Hz
        self._estop = False
        self._fault_flag = False
        self._lost: float | None = None  # seconds without joint states when lost
        self.motion: RosMotion | None = None
        self.joint_state_count = 0
        self.sent_count = 0  # trajectories sent (the lockstep driver's barrier)
        self._lockstep = bool(getattr(self.clock, "lockstep", False))
        self._last_watchdog = time.monotonic()
        self.transport = self._make_transport()
        # deep enough that nothing is lost while this process is busy (an OMPL solve holds the interpreter ~0.5 s)
        self.node.create_subscription(JointStateMsg, self.cfg.joint_states_topic, self._on_joint_state, qos(depth=300))
        if self.cfg.estop_topic:
            self.node.create_subscription(Bool, self.cfg.estop_topic, self._on_estop, qos(depth=1, latched=True))
        if self.cfg.fault_topic:
            try:
                fault_type = _load_msg_type(self.cfg.fault_topic_type)
                self.node.create_subscription(fault_type, self.cfg.fault_topic, self._on_fault, qos(depth=1))
            except (ImportError, AttributeError):
                log.warning("arm: fault topic type %s is not importable here; %s is not watched",
                            self.cfg.fault_topic_type, self.cfg.fault_topic)
        self.node.create_timer(1.0 / self.cfg.monitor_rate_hz, self._watchdog)
        self.clock.on_rebase(self.rebase)

    def _make_transport(self):
        action_type = action_type_or_none() if self.cfg.interface in ("auto", "action") else None
        if self.cfg.interface == "action" and action_type is None:
            raise HardwareError("arm.interface is 'action' but control_msgs is not importable (install ROS 2 Jazzy's "
                                "control_msgs, or set arm.interface: topic)")
        if action_type is not None:
            return _ActionTransport(self.node, self.cfg, action_type)
        return _TopicTransport(self.node, self.cfg)

    def rebase(self, delta: float) -> None:
        """The clock's epoch moved by ``delta`` s: shift the stamps kept here."""
        with self.lock:
            self._stamp -= delta
            self._history = collections.deque(((t - delta, q) for t, q in self._history), maxlen=self._history.maxlen)
            m = self.motion
            if m is not None:
                m.sent_s -= delta
                m.tracker.t_start -= delta
                if m.stop_end is not None:
                    m.stop_end -= delta
                if m.first_motion_s is not None:
                    m.first_motion_s -= delta

    # ------------------------------------------------------------------ readiness
    def wait_ready(self, timeout_s: float | None = None) -> None:
        """Block until joint states arrive (and the controller listens); HardwareError naming what is missing."""
        timeout = self.cfg.ready_timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                have_state = self._q is not None
            if have_state and self.transport.connected():
                return
            time.sleep(0.01)
        with self.lock:
            have_state = self._q is not None
        if not have_state:
            raise HardwareError(f"no joint states on {self.cfg.joint_states_topic} within {timeout:.1f} s "
                                "(is ros2_kortex running, on this ROS_DOMAIN_ID?)")
        if not self.transport.connected():
            where = self.cfg.trajectory_topic if self.transport.name == "topic" else self.cfg.action_name
            raise HardwareError(f"no joint trajectory controller on {where} within {timeout:.1f} s")

    # ------------------------------------------------------------------ callbacks (executor thread)
    def _on_joint_state(self, msg) -> None:
        try:
            stamp_abs, q_raw, qd = decode_joint_state(msg, self._names)
        except BadMessage as e:
            self.drops.drop(e.reason, e.detail)
            return
        stamp = self.clock.from_ros(stamp_abs)
        now = self.clock.now()
        if now - stamp > max(STALE_AFTER_S, 4.0 * self.cfg.joint_state_timeout_s):
            self.drops.drop("stale", f"stamped {now - stamp:.3f} s ago (are the clocks of the robot and this machine in "
                                     "step?)")
            return
        if stamp - now > 0.5:
            self.drops.drop("stale", f"stamped {stamp - now:.3f} s in the future (clocks out of step?)")
            return
        with self.lock:
            if stamp <= self._stamp:
                self.drops.drop("stale", "not newer than the previous joint state")
                return
            ref = self._q if self._q is not None else self._reference
            q = unwrap_near(q_raw, ref, self._wrap_mask)
            self._q, self._qd, self._stamp, self._rx = q, qd, stamp, time.monotonic()
            self._history.append((stamp, q))
            self.joint_state_count += 1
            if self._lost is not None:
                log.warning("arm: joint states are back after %.2f s", self._lost)
                self._lost = None
            self._track(stamp, q, qd)

    def _on_estop(self, msg) -> None:
        with self.lock:
            engaged = bool(msg.data)
            if engaged and not self._estop:
                log.error("arm: e-stop engaged")
            self._estop = engaged
            m = self.motion
            if engaged and m is not None and not m._status.done:
                m._finish(MotionStatus.ABORTED, "estop")

    def _on_fault(self, msg) -> None:
        with self.lock:
            self._fault_flag = bool(msg.data)
            m = self.motion
            if self._fault_flag and m is not None and not m._status.done:
                m._finish(MotionStatus.ABORTED, "arm fault (controller reports an internal fault)")

    def _watchdog(self) -> None:
        if self._lockstep:  # robot time stands still between steps: silence is measured in robot time
            with self.lock:
                if self._rx is None:
                    return
                silent = self.clock.now() - self._stamp
                if silent <= self.cfg.joint_state_timeout_s:
                    return
            self._on_silence(silent)
            return
        mono = time.monotonic()
        late = mono - self._last_watchdog
        self._last_watchdog = mono
        if late > self.cfg.joint_state_timeout_s / 2:
            # This thread itself was held up (another thread kept the interpreter): joint states may be waiting
            # in the queue. Give them one period to be taken before calling them lost.
            with self.lock:
                if self._rx is not None:
                    self._rx = max(self._rx, mono - self.cfg.joint_state_timeout_s / 2)
            return
        with self.lock:
            if self._rx is None:
                return
            silent = mono - self._rx
            if silent <= self.cfg.joint_state_timeout_s:
                return
        self._on_silence(silent)

    def _on_silence(self, silent: float) -> None:
        with self.lock:
            if self._lost is None:
                log.error("arm: no joint states for %.2f s", silent)
            self._lost = silent
            m = self.motion
            if m is None or m._status.done:
                return
            reason = f"joint states lost ({silent:.2f} s without one)"
            if m._status == MotionStatus.RUNNING:  # stop from the command: the last measurement is too old
                self._begin_stop(m, MotionStatus.ABORTED, reason, measured=False, trust_command=True)
            else:  # stopping: nothing more can be known of the arm
                lost_before = m._error is not None and "joint states lost" in m._error
                m._finish(m._final, None if lost_before else reason if m._error is None else f"{m._error}; {reason}")

    # ------------------------------------------------------------------ tracking (lock held)
    def _track(self, stamp: float, q: np.ndarray, qd: np.ndarray) -> None:
        m = self.motion
        if m is None or m._status.done:
            return
        if m.first_motion_s is None and stamp >= m.sent_s and np.max(np.abs(q - m.trajectory.q[0])) > 1e-4:
            m.first_motion_s = stamp
        if m._status == MotionStatus.RUNNING:
            verdict = m.tracker.update(stamp, q, qd)
            if verdict is None:
                return
            if verdict.succeeded:
                m._finish(MotionStatus.SUCCEEDED)
            else:
                tau = stamp - m.t_start
                log.warning("arm: motion aborted: %s (%.3f s into %.3f s; command %s, measured %s)", verdict.reason, tau,
                            m.trajectory.duration, np.round(m.trajectory.sample(tau)[0], 4).tolist(),
                            np.round(q, 4).tolist())
                self._begin_stop(m, MotionStatus.ABORTED, verdict.reason, measured=True)
        elif m._status == MotionStatus.STOPPING and m.stop_end is not None:
            at_rest = bool(np.all(np.abs(qd) <= self.cfg.stopped_velocity_rad_s))
            if stamp >= m.stop_end and at_rest:
                m._finish(m._final)
            elif stamp > m.stop_end + self.cfg.goal_time_tolerance_s + 1.0:
                note = f"still moving {np.max(np.abs(qd)):.3f} rad/s after the stop"
                m._finish(m._final, note if m._error is None else f"{m._error}; {note}")

    def _stop_from(self, m: RosMotion | None, measured: bool, trust_command: bool = False) -> JointTrajectory:
        """A jerk-limited stop from the commanded state now, or from the measured one (extrapolated to now).
        A command the arm is seen not to follow is not stopped from, unless ``trust_command`` (no measurement)."""
        now = self.clock.now()
        q_meas = self._q if self._q is not None else None
        if m is not None and not measured:
            q, qd, qdd = m.trajectory.sample(now - m.t_start)
            q_then = m.trajectory.sample(self._stamp - m.t_start)[0]  # the command when last measured
            off = np.max(np.abs(q_then - q_meas)) if q_meas is not None else 0.0
            if not trust_command and off > self.tolerances.following_error_rad / 2:
                measured = True
        if m is None or measured:
            if q_meas is None:
                raise HardwareError("no joint state to stop from")
            age = max(0.0, min(now - self._stamp, 0.05))
            q, qd, qdd = q_meas + self._qd * age, self._qd.copy(), np.zeros(7)
        q = np.clip(q, self.robot.lower, self.robot.upper)
        return smooth_stop(self.robot, q, qd, qdd)

    def _send(self, traj: JointTrajectory, stamped: bool, motion: RosMotion | None = None) -> float:
        """Publish the trajectory; returns its start (robot time), taken once the message is built. ``stamped``:
        the header carries it (the controller drops what latency made past), else 0 (start on arrival).
        An error the controller reports for it (action interface) aborts ``motion``."""
        msg = trajectory_to_msg(traj, self._names, 0.0, self.cfg.point_stride)
        t_start = self.clock.now()
        if stamped:
            msg.header.stamp = s_to_stamp(self.clock.to_ros(t_start))
        self.transport.send(msg, lambda reason: self._on_controller_error(motion, reason))
        self.sent_count += 1
        return t_start

    def _on_controller_error(self, m: RosMotion | None, reason: str) -> None:
        with self.lock:
            if m is not None and m is self.motion and m._status == MotionStatus.RUNNING:
                self._begin_stop(m, MotionStatus.ABORTED, reason, measured=True)

    def _begin_stop(self, m: RosMotion, final: MotionStatus, reason: str | None, measured: bool,
                    trust_command: bool = False) -> None:
        m._final = final
        if reason is not None:
            m._error = reason
        try:
            stop = self._stop_from(m, measured, trust_command)
        except (HardwareError, RuntimeError, ValueError) as e:
            log.error("arm: no stop could be computed (%s)", e)
            m._finish(final)
            return
        m.stop_trajectory = stop
        m._status = MotionStatus.STOPPING
        m.stop_end = self._send(stop, self.cfg.stamp_stops, None) + stop.duration

    def _cancel(self, m: RosMotion) -> None:
        with self.lock:
            if m._status == MotionStatus.RUNNING:
                self._begin_stop(m, MotionStatus.CANCELLED, None, measured=False)

    # ------------------------------------------------------------------ Arm
    def joint_state(self) -> JointState:
        with self.lock:
            if self._q is None:
                raise HardwareError(f"no joint state received on {self.cfg.joint_states_topic} yet")
            return JointState(self._stamp, self._q.copy(), self._qd.copy())

    def q_at(self, stamp: float) -> np.ndarray | None:
        """Joint positions at robot time ``stamp``, interpolated between the joint states around it; None when
        the states do not cover it (or lie farther apart than a few periods)."""
        with self.lock:
            hist = list(self._history)
        if hist and hist[-1][0] < stamp <= hist[-1][0] + 1e-6:
            return hist[-1][1].copy()
        if not hist or stamp > hist[-1][0] or stamp < hist[0][0]:
            return None
        ts = np.array([h[0] for h in hist])
        i = int(np.searchsorted(ts, stamp))
        if i < len(ts) and abs(ts[i] - stamp) < 1e-9:
            return hist[i][1].copy()
        t0, q0 = hist[i - 1]
        t1, q1 = hist[i]
        if t1 - t0 > 0.25:
            return None
        s = (stamp - t0) / (t1 - t0)
        return (1.0 - s) * q0 + s * q1

    def state_gap_at(self, stamp: float) -> float:
        """Time between the joint states around ``stamp`` (inf when not covered)."""
        with self.lock:
            stamps = [h[0] for h in self._history]
        return state_gap(stamps, stamp)

    def latest_stamp(self) -> float:
        with self.lock:
            return self._stamp

    def health(self) -> ArmHealth:
        with self.lock:
            if self._estop:
                return ArmHealth(True, None)
            if self._fault_flag:
                return ArmHealth(False, "controller reports an internal fault")
            if self._q is None:
                return ArmHealth(False, "no joint states yet")
            if self._lost is not None:  # decided on the executor thread (see _watchdog)
                return ArmHealth(False, f"joint states lost ({self._lost:.2f} s)")
            return ArmHealth(False, None)

    def execute(self, trajectory: JointTrajectory) -> Motion:
        if not isinstance(trajectory, JointTrajectory):
            raise ValueError(f"trajectory: expected a JointTrajectory, got {type(trajectory).__name__}")
        if tuple(trajectory.joint_names) != JOINT_NAMES:
            raise ValueError(f"trajectory.joint_names: expected {JOINT_NAMES}")
        with self.lock:
            h = self.health()
            if h.estop:
                raise HardwareError("arm is e-stopped: no motion accepted")
            if h.fault:
                raise HardwareError(f"arm fault: {h.fault}")
            if self.motion is not None and not self.motion._status.done:
                raise HardwareError("another motion is still running; cancel it first")
            assert self._q is not None  # health() has a fault without joint states
            check_start(trajectory.q[0], self._q, self.cfg.start_tolerance_rad)
            from_rest = bool(np.all(np.abs(self._qd) <= self.cfg.stopped_velocity_rad_s)
                             and np.all(np.abs(trajectory.qd[0]) <= self.cfg.stopped_velocity_rad_s))
            on_arrival = self.cfg.start_on_arrival and from_rest
            m = RosMotion(self, trajectory, self.clock.now(), self.cfg.anchor_window_s if on_arrival else 0.0)
            if trajectory.duration <= 0.0:
                m._finish(MotionStatus.SUCCEEDED)
                return m
            self.motion = m
            m.sent_s = m.tracker.t_start = self._send(trajectory, not on_arrival, m)
            return m

    def stop(self) -> None:
        with self.lock:
            m = self.motion
            if m is not None and m._status == MotionStatus.RUNNING:
                self._begin_stop(m, MotionStatus.CANCELLED, None, measured=False)
            elif (m is None or m._status.done) and self._q is not None and np.any(
                    np.abs(self._qd) > self.cfg.stopped_velocity_rad_s):
                self._send(self._stop_from(None, measured=True), self.cfg.stamp_stops)
