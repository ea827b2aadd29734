"""The ament package that brings a pruning station up (``ros/vineprune_bringup``): what can be checked without a ROS
installation is checked here: its package.xml, that its params file holds only the node's parameters with valid
values, and that its launch file is one."""

from __future__ import annotations

import ast
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PKG = ROOT / "ros" / "vineprune_bringup"


def test_package_xml_is_a_format_3_ament_package_with_its_launch_dependencies() -> None:
    root = ET.parse(PKG / "package.xml").getroot()
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == "vineprune_bringup" == PKG.name
    assert "@" in root.find("maintainer").get("email") and root.findtext("license")
    assert {e.text for e in root.findall("exec_depend")} >= {"kortex_bringup", "realsense2_camera", "launch", "launch_ros"}
    assert root.findtext("buildtool_depend") == "ament_cmake" and root.find("export").findtext("build_type") == "ament_cmake"
    cmake = (PKG / "CMakeLists.txt").read_text()
    assert "project(vineprune_bringup" in cmake and "install(DIRECTORY launch config" in cmake


def test_the_params_file_sets_only_the_nodes_parameters_with_valid_values() -> None:
    pytest.importorskip("rclpy")
    from hardware.ros2.parameters import parameter_overrides
    from mission.ros_mission import load_robot_config
    from tests.ros2_helpers import next_domain

    cfg, ros = load_robot_config(ROOT / "config" / "robot.yaml")
    ros.network.domain_id = next_domain()
    over = parameter_overrides(["--ros-args", "--params-file", str(PKG / "config" / "vineprune.params.yaml")], ros)
    assert over["ros2.camera.color_topic"] == "/camera/camera/color/image_rect_raw" and len(over) >= 5
    _, ros2 = load_robot_config(ROOT / "config" / "robot.yaml", over)  # validates every value
    assert ros2.node.status_hz == 1.0


def test_the_launch_file_starts_the_arm_the_camera_and_the_node_with_the_params_file() -> None:
    src = (PKG / "launch" / "vineprune.launch.py").read_text()
    tree = ast.parse(src)
    assert any(isinstance(n, ast.FunctionDef) and n.name == "generate_launch_description" for n in tree.body)
    strings = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)}
    assert {"kortex_bringup", "gen3.launch.py", "realsense2_camera", "rs_launch.py", "vineprune.params.yaml"} <= strings
    assert {"vineprune", "ros", "run", "--ros-args", "--params-file"} <= strings
    assert {"robot_ip", "config", "report"} <= strings
