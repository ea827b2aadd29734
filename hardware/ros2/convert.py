"""Conversions between ROS 2 messages and the project's types, with the checks that keep bad messages out.

Every decoder raises ``BadMessage(reason, detail)``; the adapters drop the message, log the detail and count
the reason (``wrong_size``, ``wrong_encoding``, ``nan``, ``stale``, ...). Nothing that fails a check reaches
fusion or planning.
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Duration, Time
from sensor_msgs.msg import CameraInfo, Image, JointState
from trajectory_msgs.msg import JointTrajectory as JointTrajectoryMsg
from trajectory_msgs.msg import JointTrajectoryPoint

from perception.types import CameraIntrinsics
from planning.types import JointTrajectory

TWO_PI = 2.0 * math.pi


class BadMessage(ValueError):
    """A message failed validation. ``reason`` is the counter key, the text says what was wrong."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


# ---------------------------------------------------------------------------------------------- time
def stamp_to_s(stamp: Time) -> float:
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def s_to_stamp(t: float) -> Time:
    if t <= 0.0:
        return Time(sec=0, nanosec=0)
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def s_to_duration(t: float) -> Duration:
    ns = max(0, int(round(t * 1e9)))
    return Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def duration_to_s(d: Duration) -> float:
    return float(d.sec) + float(d.nanosec) * 1e-9


# ---------------------------------------------------------------------------------------------- joints
def wrap_pi(q: np.ndarray) -> np.ndarray:
    """Angles in [-pi, pi) (what ros2_kortex reports for continuous joints)."""
    return (np.asarray(q, float) + math.pi) % TWO_PI - math.pi


def unwrap_near(q_raw: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """For the joints in ``mask``, the value q_raw + 2 pi k nearest ``reference``; the others unchanged."""
    q = np.asarray(q_raw, float).copy()
    k = np.round((reference - q) / TWO_PI)
    q[mask] += (k * TWO_PI)[mask]
    return q


def joint_order(names: list[str] | tuple[str, ...], wanted: tuple[str, ...]) -> np.ndarray:
    """Indices of ``wanted`` in ``names``; BadMessage when one is missing."""
    index = {n: i for i, n in enumerate(names)}
    missing = [w for w in wanted if w not in index]
    if missing:
        raise BadMessage("missing_joints", f"joints {missing} not in {list(names)}")
    return np.array([index[w] for w in wanted], dtype=int)


def decode_joint_state(msg: JointState, wanted: tuple[str, ...]) -> tuple[float, np.ndarray, np.ndarray]:
    """(stamp s, q, qd) in the order of ``wanted``; velocity zero when the message has none."""
    names = list(msg.name)
    if len(msg.position) != len(names):
        raise BadMessage("wrong_size", f"{len(names)} names but {len(msg.position)} positions")
    if len(msg.velocity) not in (0, len(names)):
        raise BadMessage("wrong_size", f"{len(names)} names but {len(msg.velocity)} velocities")
    idx = joint_order(names, wanted)
    q = np.asarray(msg.position, float)[idx]
    qd = np.asarray(msg.velocity, float)[idx] if len(msg.velocity) else np.zeros(len(wanted))
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
        raise BadMessage("nan", "non-finite joint position or velocity")
    return stamp_to_s(msg.header.stamp), q, qd


def encode_joint_state(stamp_s: float, names: tuple[str, ...], q: np.ndarray, qd: np.ndarray,
                       effort: np.ndarray | None = None) -> JointState:
    msg = JointState()
    msg.header.stamp = s_to_stamp(stamp_s)
    msg.name = list(names)
    msg.position = np.asarray(q, float).tolist()
    msg.velocity = np.asarray(qd, float).tolist()
    if effort is not None:
        msg.effort = np.asarray(effort, float).tolist()
    return msg


# ---------------------------------------------------------------------------------------------- trajectories
def trajectory_to_msg(traj: JointTrajectory, names: tuple[str, ...], stamp_s: float = 0.0,
                      stride: int = 1) -> JointTrajectoryMsg:
    """The trajectory as a JointTrajectory message: positions, velocities and accelerations at every
    ``stride``-th sample (the last is always kept), ``header.stamp`` = its start (0: start on arrival)."""
    msg = JointTrajectoryMsg()
    msg.header.stamp = s_to_stamp(stamp_s)
    msg.joint_names = list(names)
    idx = np.arange(0, traj.t.size, max(1, stride))
    if idx[-1] != traj.t.size - 1:
        idx = np.append(idx, traj.t.size - 1)
    q, qd, qdd = traj.q[idx].tolist(), traj.qd[idx].tolist(), traj.qdd[idx].tolist()
    pts = []
    for k, i in enumerate(idx):
        p = JointTrajectoryPoint()
        p.positions = q[k]
        p.velocities = qd[k]
        p.accelerations = qdd[k]
        p.time_from_start = s_to_duration(float(traj.t[i]))
        pts.append(p)
    msg.points = pts
    return msg


def msg_to_arrays(msg: JointTrajectoryMsg, wanted: tuple[str, ...]) -> tuple[float, np.ndarray, np.ndarray, np.ndarray,
                                                                            np.ndarray]:
    """(header stamp s, t, q, qd, qdd) of a trajectory message in the order of ``wanted``. Velocities and
    accelerations missing from the points are zero; BadMessage for partial joints, ragged points or
    non-increasing times."""
    idx = joint_order(list(msg.joint_names), wanted)
    n = len(msg.points)
    j = len(msg.joint_names)
    t = np.empty(n)
    q, qd, qdd = np.zeros((n, j)), np.zeros((n, j)), np.zeros((n, j))
    for k, p in enumerate(msg.points):
        if len(p.positions) != j:
            raise BadMessage("wrong_size", f"point {k} has {len(p.positions)} positions for {j} joints")
        t[k] = duration_to_s(p.time_from_start)
        q[k] = p.positions
        if len(p.velocities):
            if len(p.velocities) != j:
                raise BadMessage("wrong_size", f"point {k} has {len(p.velocities)} velocities for {j} joints")
            qd[k] = p.velocities
        if len(p.accelerations):
            if len(p.accelerations) != j:
                raise BadMessage("wrong_size", f"point {k} has {len(p.accelerations)} accelerations for {j} joints")
            qdd[k] = p.accelerations
    if n > 1 and np.any(np.diff(t) <= 0):
        raise BadMessage("bad_timing", "time_from_start must increase strictly")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and np.all(np.isfinite(qdd))):
        raise BadMessage("nan", "non-finite trajectory values")
    return stamp_to_s(msg.header.stamp), t, q[:, idx], qd[:, idx], qdd[:, idx]


def trim_trajectory(t: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, tau0: float,
                    q_now: np.ndarray | None = None) -> JointTrajectory | None:
    """The part of a trajectory from its time ``tau0`` on, re-timed to start at 0 (what a joint trajectory
    controller executes of a trajectory stamped ``tau0`` seconds ago). A first point later than ``tau0`` is
    reached from ``q_now`` (the controller interpolates from the current state). None when all of it is past."""
    if t.size == 0:
        return None
    if t[0] > tau0 + 1e-9:  # the controller interpolates from where the arm is to the first point
        if q_now is None:
            raise ValueError("q_now: needed for a trajectory whose first point lies ahead")
        t = np.concatenate([[tau0], t])
        q = np.vstack([q_now, q])
        qd = np.vstack([np.zeros_like(q_now), qd])
        qdd = np.vstack([np.zeros_like(q_now), qdd])
    if tau0 > t[-1] + 1e-9:
        return None
    full = JointTrajectory(t - t[0], q, qd, qdd)
    tau = tau0 - t[0]
    if tau <= 1e-9:
        return full
    q0, qd0, qdd0 = full.sample(tau)
    keep = full.t > tau + 1e-6
    tt = np.concatenate([[0.0], full.t[keep] - tau])
    return JointTrajectory(tt, np.vstack([q0, full.q[keep]]), np.vstack([qd0, full.qd[keep]]),
                           np.vstack([qdd0, full.qdd[keep]]))


# ---------------------------------------------------------------------------------------------- images
_COLOR = {"rgb8": False, "bgr8": True}
_DEPTH: dict[str, np.dtype] = {"16UC1": np.dtype("u2"), "mono16": np.dtype("u2"), "32FC1": np.dtype("f4")}
_LABEL: dict[str, np.dtype] = {"mono8": np.dtype("u1"), "8UC1": np.dtype("u1"), "mono16": np.dtype("u2"), "16UC1": np.dtype("u2")}


def _pixels(msg: Image, dtype: np.dtype, channels: int, what: str) -> np.ndarray:
    h, w = int(msg.height), int(msg.width)
    if h < 1 or w < 1:
        raise BadMessage("wrong_size", f"{what}: empty image {w}x{h}")
    row = w * channels * dtype.itemsize
    step = int(msg.step)
    if step < row:
        raise BadMessage("wrong_size", f"{what}: step {step} < {row} bytes for {w} px of {msg.encoding}")
    data = msg.data
    if len(data) < step * h:
        raise BadMessage("wrong_size", f"{what}: {len(data)} bytes, expected {step * h} ({w}x{h}, step {step})")
    buf = np.frombuffer(data, dtype=np.uint8, count=step * h).reshape(h, step)[:, :row]
    dt = dtype.newbyteorder(">" if msg.is_bigendian else "<")
    arr = np.ascontiguousarray(buf).view(dt).reshape(h, w, channels) if channels > 1 else \
        np.ascontiguousarray(buf).view(dt).reshape(h, w)
    return arr.astype(dtype.newbyteorder("="), copy=False)


def decode_color(msg: Image) -> np.ndarray:
    """(H, W, 3) uint8 RGB from an rgb8 or bgr8 image."""
    if msg.encoding not in _COLOR:
        raise BadMessage("wrong_encoding", f"colour: encoding {msg.encoding!r}, expected rgb8 or bgr8")
    rgb = _pixels(msg, np.dtype("u1"), 3, "colour")
    return np.ascontiguousarray(rgb[..., ::-1]) if _COLOR[msg.encoding] else rgb


def decode_depth(msg: Image, unit_m: float = 0.001, min_m: float = 0.0, max_m: float = np.inf) -> np.ndarray:
    """(H, W) float32 metres (0 = no depth) from 16UC1 (``unit_m`` per unit, RealSense: mm) or 32FC1 (m).
    NaN, infinite or negative depth makes the image bad; depth outside [min_m, max_m] becomes no depth."""
    dtype = _DEPTH.get(msg.encoding)
    if dtype is None:
        raise BadMessage("wrong_encoding", f"depth: encoding {msg.encoding!r}, expected 16UC1 or 32FC1")
    raw = _pixels(msg, dtype, 1, "depth")
    if dtype.kind == "f":
        if not np.all(np.isfinite(raw)):
            raise BadMessage("nan", f"depth: {int(np.count_nonzero(~np.isfinite(raw)))} non-finite pixels")
        if np.any(raw < 0):
            raise BadMessage("negative", "depth: negative values")
        depth = raw.astype(np.float32, copy=True)
    else:
        depth = raw.astype(np.float32) * np.float32(unit_m)
    depth[(depth < min_m) | (depth > max_m)] = 0.0
    return depth


def decode_labels(msg: Image, what: str) -> np.ndarray:
    dtype = _LABEL.get(msg.encoding)
    if dtype is None:
        raise BadMessage("wrong_encoding", f"{what}: encoding {msg.encoding!r}, expected mono8 or mono16")
    return _pixels(msg, dtype, 1, what).copy()


def encode_image(array: np.ndarray, encoding: str, stamp_s: float, frame_id: str) -> Image:
    a = np.ascontiguousarray(array)
    msg = Image()
    msg.header.stamp = s_to_stamp(stamp_s)
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(a.shape[0]), int(a.shape[1])
    msg.encoding = encoding
    msg.is_bigendian = 0
    msg.step = int(a.strides[0])
    msg.data = a.tobytes()
    return msg


def decode_camera_info(msg: CameraInfo) -> CameraIntrinsics:
    k = np.asarray(msg.k, float)
    if k.shape != (9,) or not np.all(np.isfinite(k)):
        raise BadMessage("bad_camera_info", "K must hold 9 finite numbers")
    try:
        return CameraIntrinsics(int(msg.width), int(msg.height), float(k[0]), float(k[4]), float(k[2]), float(k[5]))
    except ValueError as e:
        raise BadMessage("bad_camera_info", str(e)) from None


def encode_camera_info(K: CameraIntrinsics, stamp_s: float, frame_id: str) -> CameraInfo:
    msg = CameraInfo()
    msg.header.stamp = s_to_stamp(stamp_s)
    msg.header.frame_id = frame_id
    msg.width, msg.height = K.width, K.height
    msg.distortion_model = "plumb_bob"
    msg.d = [0.0] * 5
    msg.k = K.K.reshape(-1).tolist()
    msg.r = np.eye(3).reshape(-1).tolist()
    P = np.zeros((3, 4))
    P[:3, :3] = K.K
    msg.p = P.reshape(-1).tolist()
    return msg
