"""Message conversion, validation, tracking and configuration of the ROS 2 adapters (no DDS traffic)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

from hardware.ros2.config import Ros2Config  # noqa: E402
from hardware.ros2.convert import (  # noqa: E402
    BadMessage,
    decode_camera_info,
    decode_color,
    decode_depth,
    decode_joint_state,
    decode_labels,
    encode_camera_info,
    encode_image,
    encode_joint_state,
    msg_to_arrays,
    trajectory_to_msg,
    trim_trajectory,
    unwrap_near,
    wrap_pi,
)
from hardware.ros2.tracking import Tolerances, TrajectoryTracker  # noqa: E402
from perception.types import CameraIntrinsics  # noqa: E402
from planning.robot_model import JOINT_NAMES  # noqa: E402
from planning.timing import ptp_trajectory  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def test_colour_rgb_and_bgr_decode_to_rgb() -> None:
    rgb = np.random.default_rng(0).integers(0, 255, (4, 5, 3), dtype=np.uint8)
    assert np.array_equal(decode_color(encode_image(rgb, "rgb8", 1.0, "cam")), rgb)
    assert np.array_equal(decode_color(encode_image(rgb[..., ::-1], "bgr8", 1.0, "cam")), rgb)


def test_colour_with_row_padding_is_read_by_step() -> None:
    rgb = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    msg = encode_image(rgb, "rgb8", 0.0, "cam")
    padded = np.zeros((2, 12), np.uint8)
    padded[:, :9] = rgb.reshape(2, 9)
    msg.step, msg.data = 12, padded.tobytes()
    assert np.array_equal(decode_color(msg), rgb)


def test_depth_16uc1_is_millimetres_and_32fc1_metres() -> None:
    mm = np.array([[0, 300], [1500, 2000]], np.uint16)
    d = decode_depth(encode_image(mm, "16UC1", 0.0, "cam"), unit_m=0.001, min_m=0.07, max_m=1.6)
    assert d.dtype == np.float32
    assert np.allclose(d, [[0.0, 0.3], [1.5, 0.0]])  # 2 m is beyond max: no depth
    m = np.array([[0.25, 0.0]], np.float32)
    assert np.allclose(decode_depth(encode_image(m, "32FC1", 0.0, "cam")), m)


def test_big_endian_depth_is_swapped() -> None:
    mm = np.array([[300, 400]], np.uint16)
    msg = encode_image(mm.astype(">u2"), "16UC1", 0.0, "cam")
    msg.is_bigendian = 1
    assert np.allclose(decode_depth(msg), [[0.3, 0.4]])


@pytest.mark.parametrize("mutate, reason", [
    (lambda m: setattr(m, "encoding", "yuv422"), "wrong_encoding"),
    (lambda m: setattr(m, "data", bytes(m.data)[:-3]), "wrong_size"),
    (lambda m: setattr(m, "step", 2), "wrong_size"),
    (lambda m: setattr(m, "width", 0), "wrong_size"),
])
def test_bad_colour_images_are_refused_with_a_reason(mutate, reason) -> None:
    msg = encode_image(np.zeros((4, 5, 3), np.uint8), "rgb8", 0.0, "cam")
    mutate(msg)
    with pytest.raises(BadMessage) as e:
        decode_color(msg)
    assert e.value.reason == reason


def test_nan_inf_and_negative_depth_are_refused() -> None:
    for bad, reason in ((np.nan, "nan"), (np.inf, "nan"), (-0.1, "negative")):
        d = np.full((3, 3), 0.4, np.float32)
        d[1, 1] = bad
        with pytest.raises(BadMessage) as e:
            decode_depth(encode_image(d, "32FC1", 0.0, "cam"))
        assert e.value.reason == reason
    with pytest.raises(BadMessage, match="wrong_encoding"):
        decode_depth(encode_image(np.zeros((2, 2), np.uint8), "mono8", 0.0, "cam"))


def test_label_images_and_camera_info_round_trip() -> None:
    ids = np.array([[0, 7], [65000, 3]], np.uint16)
    assert np.array_equal(decode_labels(encode_image(ids, "mono16", 0.0, "cam"), "ids"), ids)
    K = CameraIntrinsics.from_hfov(424, 240, 87.0)
    back = decode_camera_info(encode_camera_info(K, 2.5, "cam"))
    assert back == K
    info = encode_camera_info(K, 0.0, "cam")
    info.k[0] = float("nan")
    with pytest.raises(BadMessage, match="bad_camera_info"):
        decode_camera_info(info)


def test_joint_states_are_reordered_by_name_and_checked() -> None:
    q = np.arange(7) * 0.1
    msg = encode_joint_state(12.5, tuple(reversed(JOINT_NAMES)), q[::-1], np.zeros(7))
    stamp, q2, qd = decode_joint_state(msg, JOINT_NAMES)
    assert stamp == pytest.approx(12.5) and np.allclose(q2, q)
    msg.position = [0.0] * 6
    with pytest.raises(BadMessage, match="wrong_size"):
        decode_joint_state(msg, JOINT_NAMES)
    msg = encode_joint_state(1.0, JOINT_NAMES[:6], np.zeros(6), np.zeros(6))
    with pytest.raises(BadMessage, match="missing_joints"):
        decode_joint_state(msg, JOINT_NAMES)
    msg = encode_joint_state(1.0, JOINT_NAMES, np.full(7, np.nan), np.zeros(7))
    with pytest.raises(BadMessage, match="nan"):
        decode_joint_state(msg, JOINT_NAMES)


def test_wrapped_joints_unwrap_continuously_near_the_reference() -> None:
    mask = np.array([True, False, True, False, True, False, True])
    ref = np.array([0.0, 0.0, 3.14, 0.0, 0.0, 0.0, -1.57])
    q_true = np.array([0.1, 0.2, 3.30, -2.5, 0.0, 0.5, -4.0])
    got = unwrap_near(wrap_pi(q_true), ref, mask)
    assert np.allclose(got, np.where(mask, q_true, wrap_pi(q_true)))
    assert wrap_pi(np.array([math.pi + 0.1]))[0] == pytest.approx(-math.pi + 0.1)


def test_trajectory_message_round_trip_and_trim(robot) -> None:
    traj = ptp_trajectory(robot, robot.named("fold"), robot.named("detect"))
    msg = trajectory_to_msg(traj, JOINT_NAMES, stamp_s=100.25, stride=3)
    assert msg.header.stamp.sec == 100 and msg.header.stamp.nanosec == 250_000_000
    assert len(msg.points) == len(range(0, traj.t.size, 3)) + (0 if (traj.t.size - 1) % 3 == 0 else 1)
    stamp, t, q, qd, qdd = msg_to_arrays(msg, JOINT_NAMES)
    assert stamp == pytest.approx(100.25) and t[-1] == pytest.approx(traj.duration)
    assert np.allclose(q[-1], traj.q[-1])
    full = trim_trajectory(traj.t, traj.q, traj.qd, traj.qdd, 0.0)
    assert full.duration == pytest.approx(traj.duration)
    late = trim_trajectory(traj.t, traj.q, traj.qd, traj.qdd, 0.3)
    assert late.duration == pytest.approx(traj.duration - 0.3)
    assert np.allclose(late.q[0], traj.sample(0.3)[0])
    assert trim_trajectory(traj.t, traj.q, traj.qd, traj.qdd, traj.duration + 1.0) is None
    ahead = trim_trajectory(traj.t + 0.5, traj.q, traj.qd, traj.qdd, 0.0, q_now=traj.q[0])
    assert ahead.duration == pytest.approx(traj.duration + 0.5)  # reached from where the arm is


def test_partial_or_ragged_trajectories_are_refused(robot) -> None:
    traj = ptp_trajectory(robot, robot.named("fold"), robot.named("detect"))
    msg = trajectory_to_msg(traj, JOINT_NAMES)
    msg.joint_names = list(JOINT_NAMES[:6])
    with pytest.raises(BadMessage):
        msg_to_arrays(msg, JOINT_NAMES)
    msg = trajectory_to_msg(traj, JOINT_NAMES)
    msg.points[3].positions = [0.0] * 6
    with pytest.raises(BadMessage, match="wrong_size"):
        msg_to_arrays(msg, JOINT_NAMES)


def test_tracker_success_following_error_goal_and_anchoring(robot) -> None:
    traj = ptp_trajectory(robot, robot.named("fold"), robot.named("detect"))
    tol = Tolerances()
    tr = TrajectoryTracker(traj, 10.0, tol)
    for t in np.arange(0.0, traj.duration, 0.01):
        assert tr.update(10.0 + t, traj.sample(t)[0], traj.sample(t)[1]) is None
    v = tr.update(10.0 + traj.duration, traj.q[-1], np.zeros(7))
    assert v is not None and v.succeeded
    # a joint that stays behind by more than 5 deg
    tr = TrajectoryTracker(traj, 0.0, tol)
    verdicts = [tr.update(t, traj.q[0], np.zeros(7)) for t in np.arange(0.0, traj.duration, 0.01)]
    bad = next(v for v in verdicts if v is not None)
    assert not bad.succeeded and "following error" in bad.reason
    # stops a little short of the goal: not reached within the goal time tolerance
    tr = TrajectoryTracker(traj, 0.0, tol)
    short = traj.q[-1] + 0.01
    assert tr.update(traj.duration + 0.1, short, np.zeros(7)) is None
    v = tr.update(traj.duration + tol.goal_time_tolerance_s + 0.01, short, np.zeros(7))
    assert not v.succeeded and "goal not reached" in v.reason
    # started on arrival, 40 ms late: the time origin moves by the measured latency
    tr = TrajectoryTracker(traj, 0.0, tol, anchor_window_s=0.2)
    for t in np.arange(0.0, 0.6, 0.01):
        v = tr.update(t, traj.sample(max(0.0, t - 0.04))[0], np.zeros(7))
        assert v is None
    assert tr.latency_s == pytest.approx(0.04, abs=0.011)
    # 300 ms late, past the 0.2 s window: measured, but the origin stays at the send time
    tr = TrajectoryTracker(traj, 0.0, tol, anchor_window_s=0.2)
    for t in np.arange(0.0, 0.5, 0.01):
        tr.update(t, traj.sample(max(0.0, t - 0.3))[0], np.zeros(7))
    assert tr.latency_s == pytest.approx(0.3, abs=0.011) and tr.t_start == 0.0


def test_ros2_config_defaults_and_robot_yaml_load() -> None:
    from mission.ros_mission import load_robot_config

    cfg = Ros2Config()
    assert cfg.arm.trajectory_topic == "/joint_trajectory_controller/joint_trajectory"
    assert cfg.arm.following_error_rad == pytest.approx(math.radians(5.0))
    assert cfg.camera.depth_topic == "/camera/camera/aligned_depth_to_color/image_raw"
    config, ros = load_robot_config(ROOT / "config" / "robot.yaml")
    assert ros.arm.joint_names == ("joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6", "joint_7")
    assert ros.shears.interface in ("service", "topic") and config.mission.tick_s > 0
    for model in (Ros2Config,):  # every field documented, as the project's config convention asks
        stack = [model]
        while stack:
            m = stack.pop()
            for name, f in m.model_fields.items():
                sub = f.annotation
                if isinstance(sub, type) and hasattr(sub, "model_fields"):
                    stack.append(sub)
                else:
                    assert f.description, f"{m.__name__}.{name} has no description"


def test_bad_ros2_config_names_the_key(tmp_path) -> None:
    from mission.config import ConfigError
    from mission.ros_mission import load_robot_config

    p = tmp_path / "robot.yaml"
    p.write_text("ros2:\n  arm:\n    following_error_deg: -1\n")
    with pytest.raises(ConfigError, match="ros2.arm.following_error_deg"):
        load_robot_config(p)
    p.write_text("ros2:\n  camera:\n    colour_topic: /x\n")
    with pytest.raises(ConfigError, match="unknown key"):
        load_robot_config(p)


def test_kortex_backend_without_kortex_api_says_how_to_install() -> None:
    from hardware.interfaces import HardwareError
    from hardware.ros2.config import KortexApiConfig
    from hardware.ros2.kortex import connect_kortex

    try:
        import kortex_api  # noqa: F401
    except ImportError:
        with pytest.raises(HardwareError, match="not on PyPI.*artifactory"):
            connect_kortex(KortexApiConfig())
    else:  # pragma: no cover - only where Kinova's wheel is installed
        pytest.skip("kortex_api is installed here")


def test_the_rest_of_the_project_imports_without_rclpy() -> None:
    import ast

    for package in ("trees", "behaviours", "perception", "planning", "sim_hw", "hardware"):
        for f in (ROOT / package).rglob("*.py"):
            rel = f.relative_to(ROOT).as_posix()
            if rel.startswith("hardware/ros2/") or rel in ("sim_hw/ros_nodes.py", "mission/ros_mission.py"):
                continue
            for node in ast.walk(ast.parse(f.read_text())):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                    [node.module] if isinstance(node, ast.ImportFrom) and node.module else [])
                for n in names:
                    top = n.split(".")[0]
                    assert top not in ("rclpy", "sensor_msgs", "trajectory_msgs", "std_msgs", "std_srvs"), f"{rel}: {n}"
                    assert not n.startswith("hardware.ros2") or n == "hardware.ros2.config", f"{rel}: {n}"


def test_state_gap_is_the_spacing_of_the_joint_states_around_a_stamp() -> None:
    from hardware.ros2.tracking import state_gap

    stamps = [0.0, 0.01, 0.02, 0.5, 0.51]
    assert state_gap(stamps, 0.015) == pytest.approx(0.01)
    assert state_gap(stamps, 0.3) == pytest.approx(0.48)  # a hole in the feedback: the camera refuses a pose there
    assert state_gap(stamps, 0.6) == float("inf") and state_gap(stamps, -0.1) == float("inf")
    assert state_gap([0.2], 0.2) == float("inf")


def test_check_start_names_the_joint_that_is_off() -> None:
    from hardware.ros2.tracking import check_start

    q = np.zeros(7)
    check_start(q + 0.004, q, 0.005)  # within the tolerance: nothing
    off = q.copy()
    off[3] = 0.2
    with pytest.raises(ValueError, match=r"trajectory.q\[0\]: starts 0.200 rad away .* joint_4"):
        check_start(off, q, 0.005)
