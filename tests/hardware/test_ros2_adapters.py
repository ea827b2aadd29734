"""The ROS 2 adapters against the simulated robot served as ROS 2 nodes (Fast DDS on loopback, a private
domain per test): success, cancel, tracking errors, lost joint states, e-stop, shears faults and timeouts, bad
images and bad joint states."""

from __future__ import annotations

import contextlib
import time

import numpy as np
import pytest

pytest.importorskip("rclpy")

from hardware.interfaces import CameraError, HardwareError, MotionStatus, ShearsState  # noqa: E402
from hardware.ros2.config import ShearsRosConfig  # noqa: E402
from hardware.ros2.runtime import RosRuntime, qos  # noqa: E402
from planning.timing import ptp_trajectory  # noqa: E402
from tests.ros2_helpers import connected, ros_config, sim_nodes, wait_done, wait_until  # noqa: E402

pytestmark = [pytest.mark.timeout(90), pytest.mark.serial]  # real-time threads: alone, after the parallel part


def _move(rr, robot, target: str):
    q0 = rr.arm.joint_state().q
    return rr.arm.execute(ptp_trajectory(robot, q0, robot.named(target)))


def test_motion_reaches_the_goal_and_frames_carry_the_arm_pose(robot) -> None:
    cfg = ros_config()
    with sim_nodes(cfg) as sim, connected(cfg, robot) as rr:
        assert rr.arm.health().ok
        assert np.allclose(rr.arm.joint_state().q, sim.arm.q, atol=1e-9)
        m = _move(rr, robot, "detect")
        assert wait_done(m) == MotionStatus.SUCCEEDED, m.error
        # started on arrival: the latency is measured (its size is the machine's load, not checked here)
        assert m.progress() == 1.0 and m.latency_s is not None and m.latency_s >= 0.0
        # joint_3 sits at pi here: ros2_kortex-style wrapped joint states come back unwrapped
        assert abs(sim.arm.q[2]) > 3.1
        assert np.allclose(rr.arm.joint_state().q, sim.arm.q, atol=1e-9)
        assert np.allclose(sim.arm.q, robot.named("detect"), atol=1e-6)
        assert sim.arm.violations == [] and sim.world.collisions == []
        f = rr.camera.capture()  # a fresh frame: taken at rest at the detect pose
        assert f.rgb.shape == (120, 212, 3) and f.depth_m.shape == (120, 212) and f.depth_m.dtype == np.float32
        assert np.all(np.isfinite(f.depth_m)) and f.depth_m.max() > 0.1
        assert np.allclose(f.extras["q"], sim.arm.q, atol=1e-9)
        assert np.allclose(f.T_base_camera, robot.fk(sim.arm.q, "camera_color_optical_frame"), atol=1e-9)
        assert f.extras["instance_ids"].shape == (120, 212) and f.extras["class_ids"].max() > 0
        assert f.intrinsics == sim.intrinsics
        g = rr.camera.capture()
        assert g.stamp > f.stamp  # never the same frame twice
        assert set(rr.camera.drops.as_dict()) <= {"no_camera_info"}  # at most a first image before the camera info


def test_cancel_stops_smoothly_and_a_new_motion_starts_from_there(robot) -> None:
    cfg = ros_config()
    with sim_nodes(cfg) as sim, connected(cfg, robot) as rr:
        m = _move(rr, robot, "detect")
        assert wait_until(lambda: m.progress() > 0.4)
        m.cancel()
        assert m.status() in (MotionStatus.STOPPING, MotionStatus.CANCELLED)
        assert wait_done(m, 5.0) == MotionStatus.CANCELLED and m.error is None
        assert np.max(np.abs(sim.arm.qd)) < 1e-6
        assert not np.allclose(sim.arm.q, robot.named("detect"), atol=1e-2)  # stopped on the way
        assert sim.arm.violations == []  # the ruckig stop kept every limit
        m2 = _move(rr, robot, "fold")
        assert wait_done(m2) == MotionStatus.SUCCEEDED, m2.error
        assert sim.stats["rejected"] == 0


def test_tracking_error_aborts_the_motion(robot) -> None:
    cfg = ros_config()
    with sim_nodes(cfg, faults=["exec_abort@n=1,at=0.3"]) as sim, connected(cfg, robot) as rr:
        m = _move(rr, robot, "detect")
        assert wait_done(m, 8.0) == MotionStatus.ABORTED
        assert "following error" in m.error or "goal not reached" in m.error
        assert wait_until(lambda: np.max(np.abs(sim.arm.qd)) < 1e-6, 5.0)
        m2 = _move(rr, robot, "detect")  # replanned from where the arm stopped
        assert wait_done(m2) == MotionStatus.SUCCEEDED, m2.error


def test_lost_joint_states_abort_and_fault_until_they_return(robot) -> None:
    cfg = ros_config()
    with sim_nodes(cfg) as sim, connected(cfg, robot) as rr:
        m = _move(rr, robot, "detect")
        assert wait_until(lambda: m.progress() > 0.2), (m.status(), m.error, sim.events[-3:])
        sim.pause_joint_states(0.8)
        assert wait_done(m, 3.0) == MotionStatus.ABORTED
        assert "joint states lost" in m.error
        assert not rr.arm.health().ok and "joint states lost" in rr.arm.health().fault
        with pytest.raises(HardwareError, match="joint states lost"):
            rr.arm.execute(ptp_trajectory(robot, rr.arm.joint_state().q, robot.named("fold")))
        assert wait_until(lambda: rr.arm.health().ok, 3.0)  # back once they arrive again
        assert wait_until(lambda: np.max(np.abs(sim.arm.qd)) < 1e-6, 3.0)  # the stop reached the controller
        m2 = _move(rr, robot, "fold")
        assert wait_done(m2) == MotionStatus.SUCCEEDED, m2.error


def test_estop_aborts_at_once_and_refuses_commands(robot) -> None:
    cfg = ros_config()
    with sim_nodes(cfg) as sim, connected(cfg, robot) as rr:
        m = _move(rr, robot, "detect")
        assert wait_until(lambda: m.progress() > 0.2), (m.status(), m.error, sim.events[-3:])
        sim.trip_estop()
        assert wait_done(m, 2.0) == MotionStatus.ABORTED and m.error == "estop"
        assert wait_until(lambda: rr.arm.health().estop, 2.0)
        with pytest.raises(HardwareError, match="e-stop"):
            rr.arm.execute(ptp_trajectory(robot, rr.arm.joint_state().q, robot.named("fold")))
        a = rr.shears.close()  # the blades stop where they are: a shears fault
        assert wait_done(a, 3.0) == MotionStatus.ABORTED and a.error == "estop"
        assert rr.shears.state() == ShearsState.FAULT


def test_shears_service_close_open_and_jam(robot) -> None:
    cfg = ros_config()
    with sim_nodes(cfg, faults=["shears_jam@n=2"]) as sim, connected(cfg, robot) as rr:
        a = rr.shears.close()
        assert rr.shears.state() == ShearsState.CLOSING
        assert wait_done(a) == MotionStatus.SUCCEEDED and rr.shears.state() == ShearsState.CLOSED
        with pytest.raises(HardwareError, match="can only close from open"):
            rr.shears.close()
        opening, sent = rr.shears.open(), rr.shears.sent_count
        assert rr.shears.open() is opening and rr.shears.sent_count == sent  # asked again: the same opening
        assert wait_done(opening) == MotionStatus.SUCCEEDED and rr.shears.state() == ShearsState.OPEN
        a = rr.shears.close()  # the second close jams
        assert wait_done(a) == MotionStatus.ABORTED and "jam" in a.error
        assert rr.shears.fault() == "jammed" and rr.shears.state() == ShearsState.FAULT
        with pytest.raises(HardwareError, match="open them first"):
            rr.shears.close()
        assert wait_done(rr.shears.open()) == MotionStatus.SUCCEEDED
        assert rr.shears.fault() is None and sim.shears.state() == ShearsState.OPEN
        assert [c.outcome for c in sim.world.cuts] == ["nothing", "jam"]


def test_shears_topic_interface(robot) -> None:
    cfg = ros_config()
    cfg.shears.interface = "topic"
    cfg.shears.settle_s = 0.45  # the blades' travel (0.4 s in the fake): the state topic only sees "closed"
    with sim_nodes(cfg) as sim, connected(cfg, robot) as rr:
        a = rr.shears.close()
        assert wait_done(a) == MotionStatus.SUCCEEDED and rr.shears.state() == ShearsState.CLOSED
        assert sim.shears.state() == ShearsState.CLOSED
        assert wait_done(rr.shears.open()) == MotionStatus.SUCCEEDED and sim.shears.state() == ShearsState.OPEN


def test_shears_timeout_and_missing_service_become_faults() -> None:
    from std_srvs.srv import SetBool

    from hardware.ros2.shears import RosShears

    cfg = ros_config()
    with RosRuntime(cfg.network, name="slow_io", threads=2) as server, RosRuntime(cfg.network, name="hw") as rt:
        def never_answers(request, response):
            time.sleep(1.5)
            response.success = True
            return response

        server.node.create_service(SetBool, "/slow/set_closed", never_answers)
        shears = RosShears(rt, ShearsRosConfig(service="/slow/set_closed", timeout_s=0.4, state_topic=None))
        shears.wait_ready(5.0)
        a = shears.close()
        assert wait_done(a, 3.0) == MotionStatus.ABORTED and a.error == "timeout"
        assert shears.fault() == "timeout"
        missing = RosShears(rt, ShearsRosConfig(service="/nobody/set_closed", state_topic=None))
        b = missing.close()
        assert b.status() == MotionStatus.ABORTED and "not available" in b.error
        time.sleep(1.2)  # let the slow call finish before the runtimes close


def test_bad_images_are_dropped_counted_and_never_returned(robot) -> None:
    cfg = ros_config()
    with sim_nodes(cfg) as sim, connected(cfg, robot) as rr:
        sim.corrupt_frames("nan", "encoding", "size", "stale", "nan")
        want = {"nan", "wrong_encoding", "wrong_size", "stale"}
        frames = []
        deadline = time.monotonic() + 10.0
        while not want <= set(rr.camera.drops.as_dict()) and time.monotonic() < deadline:
            with contextlib.suppress(CameraError):
                frames.append(rr.camera.capture())
        assert want <= set(rr.camera.drops.as_dict()), rr.camera.drops.as_dict()
        for f in frames:
            assert np.all(np.isfinite(f.depth_m)) and f.rgb.shape == (120, 212, 3)
            assert f.stamp > 0  # no frame stamped 5 s in the past
        assert rr.camera.drops.counts["nan"] == 2


def test_camera_without_frames_raises_camera_error(robot) -> None:
    cfg = ros_config()
    cfg.camera.capture_wait_s = 0.3
    with sim_nodes(cfg, faults=["camera_drop@p=1.0"]) as sim, connected(cfg, robot, ready=False) as rr:
        rr.arm.wait_ready(10.0)
        with pytest.raises(CameraError, match="no frame"):
            rr.camera.capture()
        assert sim.stats["frames_dropped"] > 0
        assert rr.camera.drops.counts["timeout"] == 1


def test_bad_joint_states_are_dropped(robot) -> None:
    from sensor_msgs.msg import JointState

    from hardware.ros2.convert import encode_joint_state

    cfg = ros_config()
    with sim_nodes(cfg) as sim, connected(cfg, robot) as rr, RosRuntime(cfg.network, name="bad_source") as bad:
        pub = bad.node.create_publisher(JointState, cfg.arm.joint_states_topic, qos(depth=10))
        names = tuple(cfg.arm.joint_names)
        assert wait_until(lambda: pub.get_subscription_count() > 0, 5.0)
        now = rr.clock.ros_now()
        for _ in range(3):
            pub.publish(encode_joint_state(now + 0.5 + 1.0, names, np.full(7, np.nan), np.zeros(7)))
            pub.publish(encode_joint_state(now + 0.5 + 1.0, names[:6], np.zeros(6), np.zeros(6)))
            pub.publish(encode_joint_state(now - 5.0, names, np.zeros(7), np.zeros(7)))
            time.sleep(0.05)
        assert wait_until(lambda: {"nan", "missing_joints", "stale"} <= set(rr.arm.drops.as_dict()), 3.0), \
            rr.arm.drops.as_dict()
        assert np.allclose(rr.arm.joint_state().q, sim.arm.q, atol=1e-9)  # nothing of them got through
        assert rr.arm.health().ok
