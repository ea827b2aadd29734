"""The kinematic fake served as ROS 2 nodes shaped like the real robot's: in real time, or in lockstep with the mission.

- ``joint_trajectory_controller`` (like ros2_controllers' JTC): subscribes ``trajectory_msgs/JointTrajectory``
  on ``arm.trajectory_topic``;
- ``joint_state_broadcaster``: ``sensor_msgs/JointState`` at 100 Hz, continuous joints wrapped to [-pi, pi] as
  ros2_kortex reports them;
- ``shears`` (an I/O bridge): ``std_srvs/SetBool`` service answering when the blades finished (``success: false``
  with the reason on a jam or e-stop), ``std_msgs/Bool`` command and closed-state topics;
- ``camera`` (like realsense2_camera): colour ``rgb8``, aligned depth ``16UC1`` (mm) or ``32FC1``, camera info and
  (simulator only) true class / organ id images, rendered from the arm's pose;
- ``vineprune_sim``: the e-stop state (``std_msgs/Bool``, latched), ``~/report`` (std_srvs/Trigger: the referee's
  JSON), ``~/estop`` (SetBool: true trips the e-stop, false clears it).

The controller follows Jazzy's joint_trajectory_controller where the fake can: a trajectory stamped in the past
loses the part already past, one stamped ahead starts at its stamp, a new trajectory replaces the running one, an
empty one is refused (the arm goes on), a continuous joint's positions are taken on the turn nearest the arm (the
published state, wrapped to [-pi, pi], can be echoed back), and a trajectory whose first point is far from where the
arm is is refused (the real arm would fault on its following error).
Injected faults (``sim_hw.faults``) work as in process; ``camera_drop`` counts streamed frames. Test hooks:
``pause_joint_states``, ``corrupt_frames``, ``trip_estop``.

Run it with ``serve_sim`` (blocks) or ``SimRobotNodes(...).start()`` (threads in this process), or as
``python -m sim_hw.ros_nodes --spec FILE`` (what ``run_mission_via_ros`` starts).
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field

from core.config import Strict
from core.frames import CAMERA_OPTICAL
from hardware.interfaces import HardwareError, MotionStatus, ShearsState
from hardware.ros2.config import GEN3_JOINTS, Ros2Config
from hardware.ros2.convert import (
    BadMessage,
    encode_camera_info,
    encode_image,
    encode_joint_state,
    msg_to_arrays,
    trim_trajectory,
    wrap_pi,
)
from hardware.ros2.runtime import RosRuntime, qos
from planning.config import RobotConfig
from sim_hw.config import SimConfig
from sim_hw.depth_noise import apply_depth_noise
from sim_hw.fake_camera import intrinsics_from_config
from sim_hw.faults import FaultSpec
from sim_hw.renderer import VineRenderer
from sim_hw.sim import SimRobot, build_sim

log = logging.getLogger(__name__)

CAMERA_FRAME = CAMERA_OPTICAL
BAD_KINDS = ("nan", "encoding", "size", "stale")
START_TOLERANCE_RAD = 0.02  # FakeArm.execute's: a trajectory must start this close to the arm
PACE_S = 0.004  # pause per MB published in a burst of images (s): Fast DDS's shared-memory segment drains meanwhile


class SimRosConfig(Strict):
    """How the simulated robot is served over ROS 2."""

    joint_state_hz: float = Field(100.0, gt=1.0, le=1000.0, description="joint state rate (Hz), ros2_kortex: 100")
    camera_hz: float = Field(10.0, gt=0.1, le=90.0, description="frame rate (Hz); rendering may make it lower")
    depth_encoding: Literal["16UC1", "32FC1"] = Field("16UC1", description="depth encoding (RealSense: 16UC1 mm)")
    color_encoding: Literal["rgb8", "bgr8"] = Field("rgb8", description="colour encoding (RealSense: rgb8)")
    wrap_continuous: bool = Field(True, description="report joints 1/3/5/7 wrapped to [-pi, pi] like ros2_kortex")
    publish_truth: bool = Field(True, description="publish the true class and organ id images (oracle segmenter)")
    bad_image_every: int = Field(
        0, ge=0, description="corrupt every n-th frame (0: none), cycling nan/encoding/size/stale")
    lockstep: bool = Field(
        False, description="step only on request (/vineprune_sim/step) and render frames on request: the in-process "
                           "fake, bit for bit, behind ROS 2 messages (stamps are simulated time)")


class SimRobotNodes:
    """The simulated robot on its own rclpy context: a stepping thread (real time), a camera thread and the
    executor's threads. ``start()`` returns once the nodes exist; ``stop()`` joins everything."""

    def __init__(self, sim_cfg: SimConfig | None = None, robot_cfg: RobotConfig | None = None,
                 ros_cfg: Ros2Config | None = None, node_cfg: SimRosConfig | None = None, vine=None,
                 faults: list[str] | None = None, sim: SimRobot | None = None) -> None:
        self.sim_cfg = sim_cfg or SimConfig()
        self.ros_cfg = ros_cfg or Ros2Config.for_sim()
        self.node_cfg = node_cfg or SimRosConfig()
        self.sim = sim or build_sim(self.sim_cfg, robot_cfg, vine=vine, faults=faults)
        self.arm, self.shears, self.world = self.sim.arm, self.sim.shears, self.sim.world
        self.step_s = self.sim.clock.step_s
        self.lock = threading.RLock()
        self.running = False
        self.runtime: RosRuntime | None = None
        self.t0_ros = 0.0
        self.names = tuple(self.ros_cfg.arm.joint_names)
        self.wrap_mask = np.array([n in self.ros_cfg.arm.wrapped_joints for n in GEN3_JOINTS])
        self.intrinsics = intrinsics_from_config(self.sim_cfg.camera)
        # a trajectory received and not applied yet: (stamp, t, q, qd, qdd)
        self._pending: tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
        self._js_paused_until = 0.0
        self._corrupt: list[str] = []
        self._estop_sent: bool | None = None
        self._threads: list[threading.Thread] = []
        self.stats: dict[str, Any] = {"joint_states": 0, "frames": 0, "frames_dropped": 0, "trajectories": 0,
                                      "rejected": 0, "rejected_msgs": 0, "steps": 0, "late_steps": 0, "stalls": 0,
                                      "worst_lag_ms": 0.0, "render_ms": []}
        self.events: list[dict] = []

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> SimRobotNodes:
        from sensor_msgs.msg import CameraInfo, Image, JointState
        from std_msgs.msg import Bool
        from std_srvs.srv import SetBool, Trigger
        from trajectory_msgs.msg import JointTrajectory as JointTrajectoryMsg

        rc = self.ros_cfg
        rt = RosRuntime(rc.network, name="vineprune_sim", threads=4)
        self.runtime = rt
        from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup

        jtc = rt.add_node("joint_trajectory_controller")
        jsb = rt.add_node("joint_state_broadcaster")
        shears = rt.add_node("shears")
        cam = rt.add_node("camera", namespace="/camera")
        jtc.create_subscription(JointTrajectoryMsg, rc.arm.trajectory_topic, self._on_trajectory, qos(depth=5),
                                callback_group=MutuallyExclusiveCallbackGroup())
        self.js_pub = jsb.create_publisher(JointState, rc.arm.joint_states_topic,
                                           qos(depth=10, latched=True) if self.node_cfg.lockstep else qos(depth=10))
        self.estop_pub = rt.node.create_publisher(Bool, rc.arm.estop_topic or "/vineprune/estop", qos(depth=1, latched=True))
        rt.node.create_service(Trigger, "~/report", self._on_report)
        rt.node.create_service(SetBool, "~/estop", self._on_estop)
        blocking = ReentrantCallbackGroup()
        shears.create_service(SetBool, rc.shears.service, self._on_shears_service, callback_group=blocking)
        shears.create_subscription(Bool, rc.shears.command_topic, self._on_shears_command, qos(depth=1))
        self.shears_state_pub = (shears.create_publisher(Bool, rc.shears.state_topic, qos(depth=1, latched=True))
                                 if rc.shears.state_topic else None)
        self._bool = Bool
        img_qos = qos(depth=2, reliable=rc.camera.reliability == "reliable")
        self.color_pub = cam.create_publisher(Image, rc.camera.color_topic, img_qos)
        self.depth_pub = cam.create_publisher(Image, rc.camera.depth_topic, img_qos)
        self.info_pub = cam.create_publisher(CameraInfo, rc.camera.info_topic, qos(depth=2))
        self.depth_info_pub = (cam.create_publisher(CameraInfo, rc.camera.depth_info_topic, qos(depth=2))
                               if rc.camera.depth_info_topic else None)
        self.truth_pubs = {}
        if self.node_cfg.publish_truth:
            for key, topic in (("class_ids", rc.camera.truth_class_topic), ("instance_ids", rc.camera.truth_instance_topic)):
                if topic:
                    self.truth_pubs[key] = cam.create_publisher(Image, topic, img_qos)
        self.running = True
        if self.node_cfg.lockstep:
            self._start_lockstep(rt)
            return self
        self.t0_ros = rt.now_s() - self.sim.clock.now()
        for target, name in ((self._step_loop, "sim-step"), (self._camera_loop, "sim-camera")):
            th = threading.Thread(target=target, name=name, daemon=True)
            th.start()
            self._threads.append(th)
        return self

    # ------------------------------------------------------------------ lockstep
    def _start_lockstep(self, rt: RosRuntime) -> None:
        """Steps on ``/vineprune_sim/step`` (std_msgs/String JSON ``{seq, dt, trajectories, shears}``: the
        commands sent so far, which arrive before the step is taken), answers on ``/vineprune_sim/stepped``
        (``{seq, t, estop, shears_answered}``); renders on ``/vineprune_sim/render`` (``{n}``) with the in-process
        FakeCamera and answers on ``/vineprune_sim/rendered`` (``{n, ok, reason}``). Stamps are simulated time."""
        from rclpy.callback_groups import ReentrantCallbackGroup
        from std_msgs.msg import String

        self.t0_ros = 0.0
        self._string = String
        self._rx_shears = 0
        self._answered = 0
        self._inflight: list = []
        group = ReentrantCallbackGroup()
        node = rt.node
        self.stepped_pub = node.create_publisher(String, "/vineprune_sim/stepped", qos(depth=10))
        self.rendered_pub = node.create_publisher(String, "/vineprune_sim/rendered", qos(depth=10))
        node.create_subscription(String, "/vineprune_sim/step", self._on_step, qos(depth=10), callback_group=group)
        node.create_subscription(String, "/vineprune_sim/render", self._on_render, qos(depth=10), callback_group=group)
        self._publish_state()
        self.estop_pub.publish(self._bool(data=False))
        # the camera info streams (the images come on request): the rules need the intrinsics before a frame
        assert self.runtime is not None  # start() set it (to rt)
        self.runtime.nodes[4].create_timer(
            0.5, lambda: self._publish_info(self.intrinsics, self.t0_ros + self.sim.clock.now()))

    def _publish_state(self) -> None:
        with self.lock:
            t, q, qd = self.sim.clock.now(), self.arm.q.copy(), self.arm.qd.copy()
        q_pub = np.where(self.wrap_mask, wrap_pi(q), q) if self.node_cfg.wrap_continuous else q
        self.js_pub.publish(encode_joint_state(self.t0_ros + t, self.names, q_pub, qd, np.zeros(7)))
        self.stats["joint_states"] += 1

    def _on_step(self, msg) -> None:
        req = json.loads(msg.data)
        deadline = time.monotonic() + 10.0
        while (self.stats["trajectories"] + self.stats["rejected_msgs"] < req.get("trajectories", 0)
               or self._rx_shears < req.get("shears", 0)) and time.monotonic() < deadline:
            time.sleep(0.0005)
        n = int(round(float(req["dt"]) / self.step_s))  # 0: only publish the state (a late joiner's first one)
        if n == 0:
            self._publish_state()
        for _ in range(n):
            with self.lock:
                self._apply_pending()
                self.sim.clock.advance(self.step_s)
            self.stats["steps"] += 1
            self._publish_state()
        with self.lock:
            estop = self.arm.health().estop
            closed = self.shears.state() == ShearsState.CLOSED
        if estop != self._estop_sent:
            self.estop_pub.publish(self._bool(data=bool(estop)))
            self._estop_sent = estop
        if self.shears_state_pub is not None:
            self.shears_state_pub.publish(self._bool(data=closed))
        while any(a.status().done for a in list(self._inflight)) and time.monotonic() < deadline:
            time.sleep(0.0005)  # the shears answers of this step go out before the step's answer
        self.stepped_pub.publish(self._string(data=json.dumps({
            "seq": req["seq"], "t": self.sim.clock.now(), "estop": bool(estop), "shears_answered": self._answered})))

    def _on_render(self, msg) -> None:
        from hardware.interfaces import CameraError

        req = json.loads(msg.data)
        with self.lock:
            try:
                frame = self.sim.camera.capture()
            except CameraError as e:
                self.stats["frames_dropped"] += 1
                self.rendered_pub.publish(self._string(data=json.dumps({"n": req["n"], "ok": False, "reason": str(e)})))
                return
        stamp = self.t0_ros + frame.stamp
        self._publish_info(frame.intrinsics, stamp)
        images = [(pub, frame.extras[key], "mono8" if frame.extras[key].dtype == np.uint8 else "mono16")
                  for key, pub in self.truth_pubs.items()]
        images += [(self.depth_pub, frame.depth_m.astype(np.float32), "32FC1"), (self.color_pub, frame.rgb, "rgb8")]
        for pub, arr, enc in images:
            pub.publish(encode_image(arr, enc, stamp, CAMERA_FRAME))
            time.sleep(PACE_S * arr.nbytes / 1e6)  # let the shared-memory segment drain between images
        self.stats["frames"] += 1
        self.rendered_pub.publish(self._string(data=json.dumps({"n": req["n"], "ok": True, "stamp": frame.stamp})))

    def stop(self) -> None:
        self.running = False
        for th in self._threads:
            th.join(timeout=5.0)
        self._threads.clear()
        if self.runtime is not None:
            self.runtime.close()
            self.runtime = None

    def __enter__(self) -> SimRobotNodes:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    @property
    def domain_id(self) -> int | None:
        return None if self.runtime is None else self.runtime.domain_id

    # ------------------------------------------------------------------ test hooks
    def pause_joint_states(self, seconds: float) -> None:
        """Publish no joint state for ``seconds`` of wall time (the robot keeps moving)."""
        self._js_paused_until = time.monotonic() + seconds

    def corrupt_frames(self, *kinds: str) -> None:
        """Corrupt the next frames, one kind each: nan (32FC1 depth with NaN), encoding, size, stale."""
        for k in kinds:
            if k not in BAD_KINDS:
                raise ValueError(f"corrupt_frames: unknown kind {k!r}; kinds: {', '.join(BAD_KINDS)}")
        with self.lock:
            self._corrupt.extend(kinds)

    def trip_estop(self) -> None:
        with self.lock:
            self.sim.faults.specs.append(FaultSpec("estop", t=self.sim.clock.now(), text="estop@service"))

    def report(self) -> dict:
        with self.lock:
            rep = self.sim.report()
            rep["organs_cut"] = sorted({c["organ"] for c in rep["cuts"] if c["outcome"] == "cut"})
            rep["robot_time_s"] = round(self.sim.clock.now(), 3)
            stats = dict(self.stats)
            ms = stats.pop("render_ms")
            stats["render_ms_median"] = round(float(np.median(ms)), 2) if ms else None
            rep["ros"] = stats
            rep["events"] = list(self.events)
            return rep

    # ------------------------------------------------------------------ ROS callbacks (executor threads)
    def _on_trajectory(self, msg) -> None:
        try:
            stamp, t, q, qd, qdd = msg_to_arrays(msg, self.names)
        except BadMessage as e:
            log.warning("joint_trajectory_controller: trajectory refused (%s)", e)
            self.stats["rejected"] += 1
            self.stats["rejected_msgs"] += 1
            return
        with self.lock:
            self._pending = (stamp, t, q, qd, qdd)
            self.stats["trajectories"] += 1

    def _on_shears_service(self, request, response):
        lockstep = self.node_cfg.lockstep
        with self.lock:
            try:
                action = self.shears.close() if request.data else self.shears.open()
            except HardwareError as e:
                response.success, response.message = False, str(e)
                if lockstep:
                    self._rx_shears += 1
                    self._answered += 1
                return response
            if lockstep:
                self._inflight.append(action)
                self._rx_shears += 1
        deadline = time.monotonic() + (60.0 if lockstep else 10.0)
        while self.running and not action.status().done and time.monotonic() < deadline:
            time.sleep(0.0005 if lockstep else 0.005)
        st = action.status()
        response.success = st == MotionStatus.SUCCEEDED
        response.message = action.error or (st.value if st.done else "no answer from the blades")
        if lockstep:
            with self.lock:
                self._answered += 1
                self._inflight.remove(action)
        return response

    def _on_shears_command(self, msg) -> None:
        with self.lock:
            try:
                closed = self.shears.state() == ShearsState.CLOSED
                if bool(msg.data) and not closed:
                    self.shears.close()
                elif not msg.data and self.shears.state() != ShearsState.OPEN:
                    self.shears.open()
            except HardwareError as e:
                log.warning("shears: command refused (%s)", e)

    def _on_report(self, request, response):
        response.success = True
        response.message = json.dumps(self.report())
        return response

    def _on_estop(self, request, response):
        if request.data:
            self.trip_estop()
            response.success, response.message = True, "e-stop tripped"
        else:
            with self.lock:
                self.arm.clear_estop()
            response.success, response.message = True, "e-stop cleared"
        return response

    # ------------------------------------------------------------------ stepping (sim thread)
    def _apply_pending(self) -> None:
        if self._pending is None:
            return
        arm = self.arm
        m = arm.motion
        if (m is not None and m.status() == MotionStatus.STOPPING) or arm._stop_traj is not None:
            return  # the fake is stopping on its own (an injected abort): take the command once at rest
        stamp, t, q, qd, qdd = self._pending
        now = self.sim.clock.now()
        if len(t) == 0:  # Jazzy's controller refuses an empty trajectory ("Empty trajectory received.")
            self._pending = None
            log.warning("joint_trajectory_controller: empty trajectory received: ignored")
            self.stats["rejected"] += 1
            self.events.append({"stamp": round(now, 4), "event": "trajectory_refused", "reason": "empty"})
            return
        if stamp > 0 and self.t0_ros + now < stamp - 1e-9:
            return  # stamped ahead: it starts at its stamp (the running one, if any, goes on until then)
        self._pending = None
        if self.node_cfg.wrap_continuous:  # continuous joints: the turn of the trajectory nearest the arm
            turns = np.round((arm.q - q[0]) / (2.0 * np.pi)) * self.wrap_mask
            q = q + 2.0 * np.pi * turns
        tau0 = max(0.0, self.t0_ros + now - stamp) if stamp > 0 else 0.0
        try:
            traj = trim_trajectory(t, q, qd, qdd, tau0, q_now=arm.q)
        except ValueError as e:
            log.warning("joint_trajectory_controller: trajectory refused (%s)", e)
            self.stats["rejected"] += 1
            return
        if traj is None:
            log.warning("joint_trajectory_controller: every point lies in the past (%.3f s late): ignored", tau0)
            self.stats["rejected"] += 1
            return
        gap = float(np.max(np.abs(traj.q[0] - arm.q)))
        self.events.append({"stamp": round(now, 4), "event": "trajectory", "late_s": round(tau0, 4),
                            "gap_rad": round(gap, 5), "duration_s": round(traj.duration, 3), "points": int(len(t))})
        if gap > START_TOLERANCE_RAD:  # the real arm would jump and fault on its following error: refuse
            log.warning("joint_trajectory_controller: trajectory refused (starts %.3f rad from the arm)", gap)
            self.stats["rejected"] += 1
            self.events.append({"stamp": round(now, 4), "event": "trajectory_refused", "reason": f"start {gap:.3f} rad away"})
            return
        if m is not None and m.status() == MotionStatus.RUNNING:  # replaced by the new trajectory
            m._status = MotionStatus.CANCELLED
            m._error = "replaced"
        try:
            arm.execute(traj)
        except (ValueError, HardwareError) as e:
            log.warning("joint_trajectory_controller: trajectory refused (%s)", e)
            self.stats["rejected"] += 1
            self.events.append({"stamp": round(now, 4), "event": "trajectory_refused", "reason": str(e)})

    def _step_loop(self) -> None:
        every = max(1, int(round(1.0 / (self.node_cfg.joint_state_hz * self.step_s))))
        wall0 = time.monotonic() - self.sim.clock.now()
        names = self.names
        last_shears = None
        k = 0
        behind = False  # in a stall: more than 50 ms behind real time, catching up
        while self.running:
            with self.lock:
                self._apply_pending()
                self.sim.clock.advance(self.step_s)
                t = self.sim.clock.now()
                q, qd = self.arm.q.copy(), self.arm.qd.copy()
                estop = self.arm.health().estop
                closed = self.shears.state() == ShearsState.CLOSED
            self.stats["steps"] += 1
            k += 1
            if k % every == 0 and time.monotonic() >= self._js_paused_until:
                q_pub = np.where(self.wrap_mask, wrap_pi(q), q) if self.node_cfg.wrap_continuous else q
                self.js_pub.publish(encode_joint_state(self.t0_ros + t, names, q_pub, qd, np.zeros(7)))
                self.stats["joint_states"] += 1
            if estop != self._estop_sent or k % 100 == 0:
                self.estop_pub.publish(self._bool(data=bool(estop)))
                self._estop_sent = estop
            if self.shears_state_pub is not None and (closed != last_shears or k % 20 == 0):
                self.shears_state_pub.publish(self._bool(data=closed))
                last_shears = closed
            lag = wall0 + t - time.monotonic()
            if lag > 0:
                time.sleep(lag)
            if lag < -0.05:  # starved (the host's other threads and processes): catch up without sleeping
                self.stats["late_steps"] += 1
                self.stats["stalls"] += 0 if behind else 1
                self.stats["worst_lag_ms"] = max(self.stats["worst_lag_ms"], round(-1e3 * lag, 1))
            behind = lag < -0.05 or (behind and lag < 0.0)  # a stall ends when the loop is back on time

    # ------------------------------------------------------------------ camera (camera thread)
    def _camera_loop(self) -> None:
        cfg = self.sim_cfg
        renderer = None
        vine_version = None
        period = 1.0 / self.node_cfg.camera_hz
        next_t = time.monotonic()
        index = 0
        rc = self.ros_cfg.camera
        while self.running:
            next_t += period
            wait = next_t - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            else:
                next_t = time.monotonic()
            if self.color_pub.get_subscription_count() == 0 and self.depth_pub.get_subscription_count() == 0:
                continue
            with self.lock:
                t = self.sim.clock.now()
                T_world_camera = self.sim.world.T_world(self.arm.q, CAMERA_FRAME)
                dropped = self.sim.faults.opportunity("camera_drop", t) is not None
                if renderer is None or self.sim.vine.version != vine_version:
                    vine_copy = self.sim.vine.copy()
                    vine_version = self.sim.vine.version
                    if renderer is None:
                        renderer = VineRenderer(vine_copy, cfg.camera.min_range_m, cfg.camera.max_range_m)
                    else:
                        renderer.vine = vine_copy
                bad = self._corrupt.pop(0) if self._corrupt else None
            index += 1
            if bad is None and self.node_cfg.bad_image_every and index % self.node_cfg.bad_image_every == 0:
                bad = BAD_KINDS[(index // self.node_cfg.bad_image_every) % len(BAD_KINDS)]
            if dropped:
                self.stats["frames_dropped"] += 1
                continue
            t_r = time.perf_counter()
            rng = np.random.default_rng([self.sim_cfg.seed, 31, index])
            res = renderer.render(T_world_camera, self.intrinsics, rng)
            depth = apply_depth_noise(res.depth_m, res.cos_incidence, res.radius_m, self.intrinsics.fx, cfg.depth_noise,
                                      rng)
            self.stats["render_ms"].append((time.perf_counter() - t_r) * 1000.0)
            if len(self.stats["render_ms"]) > 1000:
                del self.stats["render_ms"][:500]
            self._publish_frame(self.t0_ros + t, res, depth, bad, rc)

    def _publish_info(self, intrinsics, stamp: float) -> None:
        """The colour camera info and, as realsense2_camera publishes it with align_depth, the aligned depth's."""
        msg = encode_camera_info(intrinsics, stamp, CAMERA_FRAME)
        self.info_pub.publish(msg)
        if self.depth_info_pub is not None:
            self.depth_info_pub.publish(msg)

    def _publish_frame(self, stamp: float, res, depth: np.ndarray, bad: str | None, rc) -> None:
        rgb = res.rgb if self.node_cfg.color_encoding == "rgb8" else res.rgb[..., ::-1]
        if self.node_cfg.depth_encoding == "16UC1":
            depth_img = np.round(depth * 1000.0).clip(0, 65535).astype(np.uint16)
        else:
            depth_img = depth.astype(np.float32)
        color_msg = encode_image(rgb, self.node_cfg.color_encoding, stamp, CAMERA_FRAME)
        depth_msg = encode_image(depth_img, self.node_cfg.depth_encoding, stamp, CAMERA_FRAME)
        if bad == "nan":
            d = depth.astype(np.float32).copy()
            d[: max(1, d.shape[0] // 10), :] = np.nan
            depth_msg = encode_image(d, "32FC1", stamp, CAMERA_FRAME)
        elif bad == "encoding":
            color_msg.encoding = "yuv422"
        elif bad == "size":
            color_msg.data = bytes(color_msg.data)[: len(color_msg.data) // 2]
        elif bad == "stale":
            stamp -= 5.0
            color_msg = encode_image(rgb, self.node_cfg.color_encoding, stamp, CAMERA_FRAME)
            depth_msg = encode_image(depth_img, self.node_cfg.depth_encoding, stamp, CAMERA_FRAME)
        self._publish_info(self.intrinsics, stamp)
        msgs = []
        for key, pub in self.truth_pubs.items():
            arr = res.class_ids if key == "class_ids" else res.instance_ids
            msgs.append((pub, encode_image(arr, "mono8" if arr.dtype == np.uint8 else "mono16", stamp, CAMERA_FRAME)))
        msgs += [(self.depth_pub, depth_msg), (self.color_pub, color_msg)]
        for pub, msg in msgs:
            pub.publish(msg)
            time.sleep(PACE_S * len(msg.data) / 1e6)  # let the shared-memory segment drain between images
        self.stats["frames"] += 1


def _with_overrides(sim_cfg: SimConfig, seed: int | None, vine: str | None) -> SimConfig:
    sim_cfg = sim_cfg.model_copy(deep=True)
    if seed is not None:
        sim_cfg.seed = seed
    if vine is not None:
        sim_cfg.vine = vine
    return sim_cfg


def serve_sim(config, seed: int | None = None, vine: str | None = None, faults: list[str] | None = None,
              ros_cfg: Ros2Config | None = None, node_cfg: SimRosConfig | None = None, domain_id: int | None = None,
              duration_s: float | None = None, announce=print) -> dict:
    """Serve the simulated robot of ``config`` (anything with ``.sim`` and ``.robot``) until SIGINT/SIGTERM
    or ``duration_s``; returns the referee's report. ``announce`` gets one JSON line once the nodes are up."""
    ros_cfg = (ros_cfg or Ros2Config.for_sim()).model_copy(deep=True)
    if domain_id is not None:
        ros_cfg.network.domain_id = domain_id
    nodes = SimRobotNodes(_with_overrides(config.sim, seed, vine), config.robot, ros_cfg, node_cfg, faults=faults)
    stop = threading.Event()
    previous = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, lambda *_: stop.set())
    try:
        nodes.start()
        if announce is not None:
            announce(json.dumps({"ready": True, "domain_id": nodes.domain_id, "vine": nodes.sim.vine.name,
                                 "seed": nodes.sim_cfg.seed, "faults": [s.text for s in nodes.sim.faults.specs]}))
        stop.wait(timeout=duration_s)
        return nodes.report()
    finally:
        nodes.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def main(argv: list[str] | None = None) -> int:
    """``python -m sim_hw.ros_nodes --spec FILE``: FILE holds JSON ``{"sim", "robot", "ros2", "node", "faults",
    "report"}`` (sections as in the config). Prints one ``ready`` JSON line, serves until SIGINT/SIGTERM, then
    writes the referee's report to ``report`` when given."""
    p = argparse.ArgumentParser(description=main.__doc__)
    p.add_argument("--spec", required=True, help="JSON file with the sim, robot and ros2 sections")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="sim %(levelname)s %(name)s: %(message)s")
    spec = json.loads(Path(args.spec).read_text())

    class _Cfg:
        sim = SimConfig.model_validate(spec.get("sim", {}))
        robot = RobotConfig.model_validate(spec.get("robot", {}))

    ros_cfg = Ros2Config.model_validate(spec["ros2"]) if spec.get("ros2") else None
    node_cfg = SimRosConfig.model_validate(spec.get("node", {}))
    rep = serve_sim(_Cfg, faults=spec.get("faults") or [], ros_cfg=ros_cfg, node_cfg=node_cfg,
                    announce=lambda line: print(line, flush=True))
    if spec.get("report"):
        Path(spec["report"]).write_text(json.dumps(rep))
    return 0


if __name__ == "__main__":
    sys.exit(main())
