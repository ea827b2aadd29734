"""The D405 through realsense2_camera: colour, depth aligned to colour and the colour camera info, paired by
stamp; each frame gets the arm pose at its stamp (joint states interpolated) and the hand-eye transform of the
robot model, so ``T_base_camera`` is ``camera_color_optical_frame`` in ``base_link`` when the frame was taken.

The lens distortion of the camera info (``plumb_bob`` or ``rational_polynomial``: realsense2_camera publishes the
D405's unrectified) is taken out of the frames ``capture()`` returns (``hardware.ros2.undistort``), so perception
gets the pinhole images it assumes.

Checks on the way in (a failing message is dropped, logged and counted by reason, see ``drops``):
encodings (colour ``rgb8``/``bgr8``, depth ``16UC1`` in ``depth_unit_m`` or ``32FC1`` in m), sizes (data
length, step, colour and depth and camera info agreeing), NaN / infinite / negative depth, stale or
out-of-order stamps, colour or depth that never finds its pair. ``capture()`` also refuses frames older than
``max_age_s`` and frames with no arm pose, so nothing unchecked reaches fusion or planning.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from core.frames import CAMERA_OPTICAL
from hardware.interfaces import Camera, CameraError
from hardware.ros2.clock import LockstepClock, RosClock
from hardware.ros2.config import CameraRosConfig
from hardware.ros2.convert import BadMessage, decode_camera_info, decode_color, decode_depth, decode_labels, stamp_to_s
from hardware.ros2.runtime import RosRuntime, qos
from hardware.ros2.undistort import Undistortion
from hardware.ros2.validation import DropCounter
from perception.types import CameraIntrinsics, RGBDFrame
from planning.robot_model import RobotModel

log = logging.getLogger(__name__)

CAMERA_FRAME = CAMERA_OPTICAL


@dataclass
class _Frame:
    seq: int
    stamp: float  # robot time
    rgb: np.ndarray
    depth: np.ndarray
    intrinsics: CameraIntrinsics
    extras: dict = field(default_factory=dict)
    undistortion: Undistortion | None = None  # the lens model to take out at capture (None: pinhole already)


class RosCamera(Camera):
    """``pose_source``: the arm adapter (``q_at(stamp)``, ``latest_stamp()``, ``state_gap_at(stamp)``)."""

    def __init__(self, runtime: RosRuntime, cfg: CameraRosConfig | None, robot: RobotModel, pose_source,
                 clock: RosClock | LockstepClock) -> None:
        from sensor_msgs.msg import CameraInfo, Image

        self.cfg = cfg or CameraRosConfig()
        self.robot = robot
        self.pose_source = pose_source
        self.clock = clock
        self.node = runtime.node
        self.drops = DropCounter("camera", log)
        self.cond = threading.Condition()
        self._info: CameraIntrinsics | None = None
        self._undistortion: Undistortion | None = None
        self._undistortion_of: tuple | None = None  # (model, coefficients) it was built for
        self._pending: dict[str, dict[int, object]] = {"color": {}, "depth": {}}
        if self.cfg.truth_class_topic:
            self._pending["class_ids"] = {}
        if self.cfg.truth_instance_topic:
            self._pending["instance_ids"] = {}
        self._latest: _Frame | None = None
        self._arrivals: deque[float] = deque(maxlen=11)  # when the last valid frames came (monotonic s)
        self._last_stamp = -np.inf
        self._returned = -1
        self._seq = 0
        self.trigger = None  # lockstep: a callable rendering one frame now, returning (ok, reason)
        self.received = 0  # valid frames assembled
        self.captured = 0  # frames returned by capture()
        self.wait_s = 0.0  # time capture() spent waiting for frames
        img_qos = qos(depth=4, reliable=self.cfg.reliability == "reliable")
        topics: dict[str, str | None] = {"color": self.cfg.color_topic, "depth": self.cfg.depth_topic,
                                         "class_ids": self.cfg.truth_class_topic, "instance_ids": self.cfg.truth_instance_topic}
        for key in self._pending:
            # (the cast: mypy cannot infer a lambda with a default argument; rclpy calls it with the message only)
            self.node.create_subscription(Image, cast(str, topics[key]),
                                          cast("Callable[[Image], None]", lambda m, k=key: self._on_image(k, m)), img_qos)
        self.node.create_subscription(CameraInfo, self.cfg.info_topic, self._on_info, qos(depth=2))

    @property
    def intrinsics(self) -> CameraIntrinsics | None:
        """The colour camera's intrinsics from the latest camera info (None before one came)."""
        with self.cond:
            return self._info

    def rebase(self, delta: float) -> None:
        """The clock's epoch moved by ``delta`` s: shift the stamps kept here."""
        with self.cond:
            self._last_stamp -= delta
            if self._latest is not None:
                self._latest.stamp -= delta

    @property
    def frames_dropped(self) -> int:
        return self.drops.total

    def wait_ready(self, timeout_s: float = 10.0) -> None:
        """Block until a valid frame came (only the camera info when frames come on request)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.cond:
                if self._latest is not None or (self.trigger is not None and self._info is not None):
                    return
                self.cond.wait(0.05)
        with self.cond:
            if self._latest is None:
                missing = "camera info" if self._info is None else "a valid colour + depth pair"
                raise CameraError(f"no {missing} from realsense2_camera within {timeout_s:.1f} s "
                                  f"({self.cfg.color_topic}, {self.cfg.depth_topic}, {self.cfg.info_topic})")

    # ------------------------------------------------------------------ callbacks (executor thread)
    def _on_info(self, msg) -> None:
        try:
            K = decode_camera_info(msg)
            with self.cond:
                same = self._info == K and self._undistortion_of == (msg.distortion_model, tuple(msg.d))
            und = self._undistortion if same else Undistortion.of(K, msg.distortion_model, msg.d)
        except BadMessage as e:
            self.drops.drop(e.reason, f"camera info: {e.detail}")
            return
        except ValueError as e:
            self.drops.drop("bad_camera_info", f"camera info: {e}")
            return
        with self.cond:
            self._info, self._undistortion = K, und
            self._undistortion_of = (msg.distortion_model, tuple(msg.d))

    def _on_image(self, key: str, msg) -> None:
        stamp_ns = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        stamp = self.clock.from_ros(stamp_to_s(msg.header.stamp))
        now = self.clock.now()
        if now - stamp > self.cfg.max_age_s:
            self.drops.drop("stale", f"{key} stamped {now - stamp:.3f} s ago")
            return
        if stamp <= self._last_stamp:
            self.drops.drop("stale", f"{key} not newer than the last frame")
            return
        with self.cond:
            pend = self._pending[key]
            pend[stamp_ns] = msg
            # forget what can no longer pair: older than the last frame or than max_age
            for k, p in self._pending.items():
                for s in [s for s in p if (s * 1e-9 - self.clock.epoch_s) < now - self.cfg.max_age_s]:
                    del p[s]
                    self.drops.drop("unpaired", f"{k} at {s} never found its pair")
            msgs = self._match(stamp_ns)
            if msgs is None:
                return
            for k, (s, _) in msgs.items():
                del self._pending[k][s]
            info, und = self._info, self._undistortion
        self._assemble(msgs, info, und)

    def _match(self, stamp_ns: int) -> dict[str, tuple[int, object]] | None:
        """One message of every stream within the pair tolerance of ``stamp_ns``, as (stamp ns, message)
        (lock held); None while a stream has none yet."""
        tol = int(self.cfg.pair_tolerance_s * 1e9)
        found: dict[str, tuple[int, object]] = {}
        for k, p in self._pending.items():
            best = min(p, key=lambda s: abs(s - stamp_ns), default=None)
            if best is None or abs(best - stamp_ns) > tol:
                return None
            found[k] = (best, p[best])
        return found

    def _assemble(self, msgs: dict, info: CameraIntrinsics | None, und: Undistortion | None = None) -> None:
        color = msgs["color"][1]
        stamp = self.clock.from_ros(stamp_to_s(color.header.stamp))  # as the joint states' stamps are read
        try:
            if info is None:
                raise BadMessage("no_camera_info", f"no camera info on {self.cfg.info_topic} yet")
            rgb = decode_color(color)
            depth = decode_depth(msgs["depth"][1], self.cfg.depth_unit_m, self.cfg.min_depth_m, self.cfg.max_depth_m)
            shape = (info.height, info.width)
            if rgb.shape[:2] != shape:
                raise BadMessage("wrong_size", f"colour {rgb.shape[1]}x{rgb.shape[0]} but camera info {info.width}x"
                                               f"{info.height}")
            if depth.shape != shape:
                raise BadMessage("wrong_size", f"depth {depth.shape[1]}x{depth.shape[0]} is not aligned to colour "
                                               f"{info.width}x{info.height} (align_depth.enable:=true?)")
            extras = {}
            for key in ("class_ids", "instance_ids"):
                if key in msgs:
                    arr = decode_labels(msgs[key][1], key)
                    if arr.shape != shape:
                        raise BadMessage("wrong_size", f"{key} {arr.shape[1]}x{arr.shape[0]}, colour {info.width}x"
                                                       f"{info.height}")
                    extras[key] = arr
        except BadMessage as e:
            self.drops.drop(e.reason, e.detail)
            return
        with self.cond:
            if stamp <= self._last_stamp:
                self.drops.drop("stale", "frame not newer than the last one")
                return
            self._seq += 1
            self.received += 1
            self._last_stamp = stamp
            self._latest = _Frame(self._seq, stamp, rgb, depth, info, extras, und)
            self._arrivals.append(time.monotonic())
            self.cond.notify_all()

    # ------------------------------------------------------------------ Camera
    def capture(self) -> RGBDFrame:
        """The newest valid frame not returned before (taken after this call with ``fresh_frames``), waiting up
        to ``capture_wait_s`` for one, with the arm pose at its stamp. CameraError when none comes, it is stale,
        or the arm pose at its stamp is unknown."""
        t_call = self.clock.now() - 1e-6 if self.cfg.fresh_frames else -np.inf
        if self.trigger is not None:  # a simulator rendering on request (lockstep)
            ok, reason = self.trigger()
            if not ok:
                self.drops.drop("dropped", reason)
                raise CameraError(reason)
        deadline = time.monotonic() + self.capture_wait()

        def ready() -> bool:
            f = self._latest
            return f is not None and f.seq != self._returned and f.stamp >= t_call

        t_wait = time.perf_counter()
        with self.cond:
            while not ready():
                left = deadline - time.monotonic()
                if left <= 0:
                    what = "no frame yet" if self._latest is None else "no new frame"
                    waited = self.capture_wait()
                    self.drops.drop("timeout", f"{what} within {waited:.2f} s of the capture")
                    raise CameraError(f"{what} within {waited:.2f} s")
                self.cond.wait(left)
            f = self._latest
            assert f is not None  # ready()
            self._returned = f.seq
        self.wait_s += time.perf_counter() - t_wait
        age = self.clock.now() - f.stamp
        if age > self.cfg.max_age_s:
            self.drops.drop("stale", f"newest frame is {age:.3f} s old at capture")
            raise CameraError(f"stale frame ({age:.2f} s old)")
        q = self._pose_at(f.stamp)
        if q is None:
            self.drops.drop("no_pose", f"no joint states around the frame stamp {f.stamp:.3f}")
            raise CameraError("no arm pose at the frame's stamp")
        T_base_camera = self.robot.fk(q, CAMERA_FRAME)
        self.captured += 1
        extras = dict(f.extras)
        rgb, depth = f.rgb, f.depth
        if f.undistortion is not None:  # here, not on arrival: only the frames used pay for it
            rgb, depth = f.undistortion.color(rgb), f.undistortion.nearest(depth)
            extras = {k: f.undistortion.nearest(v) for k, v in extras.items()}
        extras["q"] = q
        return RGBDFrame(rgb, depth, f.intrinsics, T_base_camera, f.stamp, extras=extras)

    def capture_wait(self) -> float:
        """How long ``capture()`` waits for a frame: ``capture_wait_s``, or ``capture_wait_periods`` of the measured
        frame period when that is longer (frames come slower than a camera's 30 Hz: a simulator rendering under
        load), never beyond ``capture_wait_max_s``."""
        with self.cond:
            gaps = np.diff(self._arrivals) if len(self._arrivals) > 2 else np.zeros(0)
        period = float(np.median(gaps)) if len(gaps) else 0.0
        return min(max(self.cfg.capture_wait_s, self.cfg.capture_wait_periods * period), self.cfg.capture_wait_max_s)

    def _pose_at(self, stamp: float) -> np.ndarray | None:
        deadline = time.monotonic() + self.cfg.pose_timeout_s
        while self.pose_source.latest_stamp() < stamp and time.monotonic() < deadline:
            time.sleep(0.002)
        if self.pose_source.state_gap_at(stamp) > self.cfg.pose_max_gap_s:
            return None
        return self.pose_source.q_at(stamp)
