"""The node's ROS parameters: the ros2 config keys, set the ROS way (-p, --params-file) over the robot YAML, and
declared read-only on the running node with the values the mission runs with."""

from __future__ import annotations

import pytest

pytest.importorskip("rclpy")

from hardware.ros2.config import Ros2Config  # noqa: E402
from hardware.ros2.parameters import declare_read_only, leaves, parameter_overrides  # noqa: E402
from mission.ros_mission import load_robot_config  # noqa: E402
from tests.ros2_helpers import next_domain  # noqa: E402


def _cfg() -> Ros2Config:
    cfg = Ros2Config()
    cfg.network.domain_id = next_domain()
    return cfg


def test_parameters_from_the_command_line_and_a_params_file_override_the_config(tmp_path) -> None:
    params = tmp_path / "vineprune.yaml"
    params.write_text("/**/vineprune:\n  ros__parameters:\n    camera:\n      color_topic: /cam/color/image_raw\n"
                      "    arm:\n      goal_tolerance_rad: 0.01\n")
    args = ["--ros-args", "-p", "node.status_hz:=2.0", "--params-file", str(params), "-r", "__ns:=/robot1"]
    over = parameter_overrides(args, _cfg())
    assert over == {"ros2.node.status_hz": 2.0, "ros2.camera.color_topic": "/cam/color/image_raw",
                    "ros2.arm.goal_tolerance_rad": 0.01}
    _, ros = load_robot_config(None, over)
    assert ros.camera.color_topic == "/cam/color/image_raw" and ros.node.status_hz == 2.0
    assert parameter_overrides([], _cfg()) == {}


def test_an_unknown_parameter_or_bad_ros_arguments_are_named() -> None:
    with pytest.raises(ValueError, match="'arm.speed'"):
        parameter_overrides(["--ros-args", "-p", "arm.speed:=2"], _cfg())
    with pytest.raises(ValueError, match="--ros-args"):
        parameter_overrides(["--ros-args", "-p", "no_value_here"], _cfg())


def test_the_running_node_lists_its_parameters_read_only() -> None:
    from rcl_interfaces.msg import SetParametersResult  # noqa: F401 - the message set_parameters answers with
    from rclpy.parameter import Parameter

    from hardware.ros2.runtime import RosRuntime

    cfg = _cfg()
    with RosRuntime(cfg.network, name="params_test") as rt:
        node = rt.add_node("vineprune", parameter_services=True)
        declare_read_only(node, cfg)
        names = set(node._parameters)
        assert {"arm.trajectory_topic", "camera.color_topic", "node.status_hz", "scene.wire_to_m"} <= names
        assert node.get_parameter("camera.color_topic").value == cfg.camera.color_topic
        declared = {k for k, v in leaves(cfg).items() if v is not None and v != []}
        assert declared <= names
        result = node.set_parameters([Parameter("node.status_hz", value=5.0)])[0]
        assert not result.successful and "read-only" in result.reason
