"""The ROS 2 camera adapter's frames without DDS (messages straight into its callbacks): the lens distortion of
realsense2_camera's camera info is taken out (a point seen where the lens put it is found where the pinhole camera of
the same K would have put it), and capture() waits as long as the frames' measured period asks."""

from __future__ import annotations

import numpy as np
import pytest

from hardware.ros2.undistort import Undistortion, distort
from perception.types import CameraIntrinsics

K = CameraIntrinsics(424, 240, 215.0, 215.0, 212.3, 119.6)
D405 = [-0.0518, 0.0564, -0.0008, 0.0014, -0.0187]  # a D405's colour coefficients, as realsense2_camera reports


def _spot(shape: tuple[int, int], row: float, col: float, radius: float = 2.5) -> np.ndarray:
    v, u = np.mgrid[0:shape[0], 0:shape[1]]
    return (((v - row) ** 2 + (u - col) ** 2) <= radius ** 2).astype(np.float64)


@pytest.mark.parametrize("ray", [(0.9, 0.5), (-0.9, -0.5), (0.6, -0.45), (0.0, 0.0)])
def test_a_point_lands_where_the_pinhole_camera_sees_it(ray) -> None:
    x, y = ray
    xd, yd = distort(np.array([x]), np.array([y]), np.array(D405))
    seen = _spot((K.height, K.width), float(yd[0] * K.fy + K.cy), float(xd[0] * K.fx + K.cx))
    und = Undistortion.of(K, "plumb_bob", D405)
    assert und is not None
    out = und.nearest(seen)
    rows, cols = np.nonzero(out)
    want = (y * K.fy + K.cy, x * K.fx + K.cx)
    moved = np.hypot(xd[0] * K.fx - x * K.fx, yd[0] * K.fy - y * K.fy)
    assert np.hypot(rows.mean() - want[0], cols.mean() - want[1]) < 0.6
    assert ray == (0.0, 0.0) or moved > 1.5  # away from the centre the lens really moved them (by pixels)


def test_colour_is_blended_depth_is_not() -> None:
    und = Undistortion.of(K, "plumb_bob", D405)
    depth = np.full((K.height, K.width), 0.3, np.float32)
    depth[:, K.width // 2:] = 0.5  # an edge: no depth in between may appear
    out = und.nearest(depth)
    assert set(np.unique(out)) <= {0.0, np.float32(0.3), np.float32(0.5)} and out.dtype == np.float32
    rgb = np.zeros((K.height, K.width, 3), np.uint8)
    rgb[:, K.width // 2:] = 200
    col = und.color(rgb)
    assert col.dtype == np.uint8 and col.shape == rgb.shape and len(np.unique(col)) > 3  # blended along the edge


def test_no_distortion_is_no_resampling_and_an_unknown_model_is_named() -> None:
    assert Undistortion.of(K, "plumb_bob", [0.0] * 5) is None and Undistortion.of(K, "plumb_bob", []) is None
    with pytest.raises(ValueError, match="equidistant"):
        Undistortion.of(K, "equidistant", [0.1, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="finite"):
        Undistortion.of(K, "plumb_bob", [np.nan, 0, 0, 0, 0])


class _Node:
    def create_subscription(self, *args, **kwargs) -> None:
        return None


class _Runtime:
    node = _Node()


class _Poses:
    """The arm's pose source: at rest at the detect pose."""

    def __init__(self, q) -> None:
        self.q = q

    def latest_stamp(self) -> float:
        return 1e9

    def state_gap_at(self, stamp: float) -> float:
        return 0.0

    def q_at(self, stamp: float):
        return self.q


def test_the_camera_adapter_returns_frames_with_the_camera_infos_distortion_taken_out(robot) -> None:
    """realsense2_camera's messages straight into the adapter's callbacks (no DDS): the captured frame is the
    undistorted image, the pairing and the checks as without distortion."""
    from hardware.ros2.camera import RosCamera
    from hardware.ros2.clock import LockstepClock
    from hardware.ros2.config import CameraRosConfig
    from hardware.ros2.convert import encode_camera_info, encode_image

    cam = RosCamera(_Runtime(), CameraRosConfig(), robot, _Poses(robot.named("detect")), LockstepClock())
    info = encode_camera_info(K, 0.0, "camera_color_optical_frame")
    info.d = list(D405)
    cam._on_info(info)
    x, y = 0.9, 0.5
    xd, yd = distort(np.array([x]), np.array([y]), np.array(D405))
    spot = _spot((K.height, K.width), float(yd[0] * K.fy + K.cy), float(xd[0] * K.fx + K.cx)) > 0
    rgb = np.zeros((K.height, K.width, 3), np.uint8)
    rgb[spot] = 255
    depth = np.full((K.height, K.width), 400, np.uint16)
    depth[spot] = 300
    cam._on_image("color", encode_image(rgb, "rgb8", 0.0, "camera_color_optical_frame"))
    cam._on_image("depth", encode_image(depth, "16UC1", 0.0, "camera_color_optical_frame"))
    frame = cam.capture()
    rows, cols = np.nonzero(frame.depth_m == np.float32(0.3))
    assert np.hypot(rows.mean() - (y * K.fy + K.cy), cols.mean() - (x * K.fx + K.cx)) < 0.6
    bright = np.nonzero(frame.rgb[..., 0] > 127)
    assert np.hypot(bright[0].mean() - rows.mean(), bright[1].mean() - cols.mean()) < 0.6
    assert frame.intrinsics == K and cam.frames_dropped == 0


def test_the_capture_wait_follows_the_measured_frame_period(robot) -> None:
    """Frames 0.4 s apart (a simulator rendering under load): capture() waits 2.5 periods, not the 0.3 s a 30 Hz
    camera needs; at 30 Hz the configured minimum; never beyond the cap."""
    from hardware.ros2.camera import RosCamera
    from hardware.ros2.clock import LockstepClock
    from hardware.ros2.config import CameraRosConfig

    cam = RosCamera(_Runtime(), CameraRosConfig(), robot, _Poses(robot.named("detect")), LockstepClock())
    assert cam.capture_wait() == pytest.approx(0.3)  # no frame yet
    cam._arrivals.extend(100.0 + 0.4 * np.arange(8))
    assert cam.capture_wait() == pytest.approx(1.0)
    cam._arrivals.extend(200.0 + np.arange(11) / 30.0)
    assert cam.capture_wait() == pytest.approx(0.3)
    cam._arrivals.extend(300.0 + 5.0 * np.arange(11))
    assert cam.capture_wait() == pytest.approx(3.0)
