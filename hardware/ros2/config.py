"""Typed configuration of the ROS 2 adapters (section ``ros2`` of ``config/robot.yaml``).

Topic, service and action names default to what Kinova's ros2_kortex and Intel's realsense2_camera publish
with their default launch arguments (facts in ``../shared/reference/gen3.md``); every name can be changed.
This module imports no ROS package, so the configuration validates on a machine without ROS.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, model_validator

from core.config import Strict, Vec3
from core.frames import BASE

GEN3_JOINTS = ("joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6", "joint_7")
Names7 = tuple[str, str, str, str, str, str, str]


class NetworkConfig(Strict):
    """Which DDS domain the adapters join and how far discovery reaches."""

    domain_id: int | None = Field(None, ge=0, le=232, description="ROS_DOMAIN_ID (null: the environment's, else 0)")
    discovery_range: Literal["system_default", "localhost", "subnet", "off"] = Field(
        "system_default",
        description="ROS_AUTOMATIC_DISCOVERY_RANGE (Jazzy): localhost keeps DDS on this machine; system_default: as set")
    rmw_implementation: str | None = Field(
        None, description="RMW_IMPLEMENTATION to use (null: the environment's; the PyPI wheels ship rmw_fastrtps_cpp)")


class ArmRosConfig(Strict):
    """The Gen3 through ros2_kortex's joint trajectory controller and joint state broadcaster."""

    backend: Literal["ros2_control", "kortex_api"] = Field(
        "ros2_control", description="ros2_control: ros2_kortex's controllers over ROS 2; kortex_api: Kinova's Python API")
    joint_names: Names7 = Field(
        GEN3_JOINTS, description="controller joint names in model order joint_1..joint_7 (put a tf_prefix here)")
    interface: Literal["auto", "topic", "action"] = Field(
        "auto", description="auto: the FollowJointTrajectory action when control_msgs imports, else the topic")
    trajectory_topic: str = Field(
        "/joint_trajectory_controller/joint_trajectory", description="trajectory_msgs/JointTrajectory command topic")
    action_name: str = Field(
        "/joint_trajectory_controller/follow_joint_trajectory", description="control_msgs FollowJointTrajectory action")
    joint_states_topic: str = Field("/joint_states", description="sensor_msgs/JointState from joint_state_broadcaster")
    estop_topic: str | None = Field(
        "/vineprune/estop", description="std_msgs/Bool, true while the e-stop is engaged (latched); null: none")
    fault_topic: str | None = Field(
        None, description="Bool topic, true while the arm is in fault (ros2_kortex: /fault_controller/internal_fault)")
    fault_topic_type: Literal["std_msgs/msg/Bool", "example_interfaces/msg/Bool"] = Field(
        "std_msgs/msg/Bool", description="message type of fault_topic (ros2_kortex uses example_interfaces/msg/Bool)")
    following_error_deg: float = Field(
        5.0, gt=0.0, le=30.0, description="abort when a joint lags its command by more (deg); Kinova's actuator default")
    goal_tolerance_rad: float = Field(0.005, gt=0.0, le=0.2, description="final position error to report success (rad)")
    goal_time_tolerance_s: float = Field(
        0.5, ge=0.0, le=10.0, description="time after the trajectory's end to get within the goal tolerance (s)")
    stopped_velocity_rad_s: float = Field(
        0.01, gt=0.0, le=1.0, description="joint speed below which the arm counts as at rest (rad/s)")
    start_tolerance_rad: float = Field(
        0.02, gt=0.0, le=0.5, description="a trajectory must start this close to the measured position (rad)")
    joint_state_timeout_s: float = Field(
        0.25, gt=0.0, le=5.0, description="joint states older than this: motion aborted, arm in fault (s)")
    start_on_arrival: bool = Field(
        True, description="motions from rest start when the controller gets them (stamp 0); false: stamped with the send time")
    anchor_window_s: float = Field(
        0.2, gt=0.0, le=2.0, description="start on arrival: the arm must be seen moving within this (latency, s)")
    stamp_stops: bool = Field(
        True, description="stops carry their send time, so the controller drops what latency made past")
    point_stride: int = Field(1, ge=1, le=50, description="send every n-th 10 ms sample of a trajectory (last kept)")
    wrapped_joints: tuple[str, ...] = Field(
        ("joint_1", "joint_3", "joint_5", "joint_7"),
        description="joints reported wrapped to [-pi, pi] (ros2_kortex continuous joints); unwrapped near the fold pose")
    monitor_rate_hz: float = Field(50.0, gt=1.0, le=1000.0, description="rate of the lost-joint-state check (Hz)")
    ready_timeout_s: float = Field(15.0, gt=0.0, le=300.0, description="wait for the first joint state at start-up (s)")

    @model_validator(mode="after")
    def _check(self) -> ArmRosConfig:
        if len(set(self.joint_names)) != 7:
            raise ValueError("joint_names: expected 7 distinct names")
        unknown = set(self.wrapped_joints) - set(GEN3_JOINTS)
        if unknown:
            raise ValueError(f"wrapped_joints: {sorted(unknown)} are not model joints (joint_1..joint_7)")
        return self

    @property
    def following_error_rad(self) -> float:
        return math.radians(self.following_error_deg)


class ShearsRosConfig(Strict):
    """The electric shears on an I/O line, through a std_srvs/SetBool service or a Bool command topic."""

    interface: Literal["service", "topic"] = Field(
        "service", description="service: std_srvs/SetBool (data true closes); topic: std_msgs/Bool command + state")
    service: str = Field("/shears/set_closed", description="std_srvs/SetBool service: true closes, false opens")
    command_topic: str = Field("/shears/command", description="std_msgs/Bool command topic (interface topic)")
    state_topic: str | None = Field(
        "/shears/closed", description="std_msgs/Bool, true when the blades are closed (needed by interface topic)")
    timeout_s: float = Field(2.0, gt=0.0, le=30.0, description="no answer or state within this: shears fault (s)")
    settle_s: float = Field(
        0.0, ge=0.0, le=5.0,
        description="wait after the service answers (s): 0 when it answers once the blades finished, else their travel; "
                    "interface topic: the blades' travel time (a closed switch says nothing of opening)")


class CameraRosConfig(Strict):
    """The D405 through realsense2_camera (align_depth.enable:=true)."""

    color_topic: str = Field(
        "/camera/camera/color/image_rect_raw", description="sensor_msgs/Image colour, rgb8 or bgr8 (realsense-ros 4.55 "
        "names the D405's colour image_rect_raw: it comes from the depth module; librealsense 2.57 and later: "
        "/camera/camera/color/image_raw)")
    depth_topic: str = Field(
        "/camera/camera/aligned_depth_to_color/image_raw", description="sensor_msgs/Image depth aligned to colour")
    info_topic: str = Field("/camera/camera/color/camera_info", description="sensor_msgs/CameraInfo of the colour image "
                            "(its plumb_bob distortion is taken out of the frames)")
    depth_info_topic: str | None = Field(
        "/camera/camera/aligned_depth_to_color/camera_info", description="sensor_msgs/CameraInfo of the aligned depth "
        "(the simulator publishes it as realsense2_camera does; the adapter reads the colour one, which it equals)")
    truth_class_topic: str | None = Field(
        None, description="simulator only: per-pixel true class ids (mono8), for the oracle segmenter")
    truth_instance_topic: str | None = Field(
        None, description="simulator only: per-pixel true organ ids (mono16), for the oracle segmenter")
    reliability: Literal["reliable", "best_effort"] = Field(
        "reliable", description="image QoS (realsense2_camera's default image_qos SYSTEM_DEFAULT is reliable)")
    depth_unit_m: float = Field(0.001, gt=0.0, le=1.0, description="metres per unit of 16UC1 depth (RealSense: 1 mm)")
    min_depth_m: float = Field(0.07, ge=0.0, le=1.0, description="depth closer than this is no depth (m)")
    max_depth_m: float = Field(1.5, gt=0.1, le=20.0, description="depth farther than this is no depth (m)")
    pair_tolerance_s: float = Field(
        0.005, ge=0.0, le=0.1, description="colour and depth stamps this close form one frame (s)")
    max_age_s: float = Field(0.5, gt=0.0, le=10.0, description="frames older than this are stale (s)")
    capture_wait_s: float = Field(
        0.3, ge=0.0, le=5.0, description="capture() waits at least this long for a frame newer than the last one (s)")
    capture_wait_periods: float = Field(
        2.5, ge=0.0, le=20.0, description="... and at least this many of the camera's frame periods, as measured (the "
        "median interval of the last 10 frames: a simulator rendering slowly under load, a camera at a low rate)")
    capture_wait_max_s: float = Field(
        3.0, gt=0.0, le=30.0, description="capture() never waits longer than this for a frame (s)")
    fresh_frames: bool = Field(
        True, description="capture() returns a frame taken after the call (waits up to a frame period and the latency)")
    pose_timeout_s: float = Field(
        0.1, ge=0.0, le=2.0, description="wait for joint states to cover a frame's stamp (s)")
    pose_max_gap_s: float = Field(
        0.05, gt=0.0, le=1.0, description="joint states around a frame stamp may be this far apart (s)")


class MissionNodeConfig(Strict):
    """The vineprune node: operator services and what it publishes."""

    node_name: str = Field("vineprune", description="node name")
    frame_id: str = Field(BASE, description="frame of the published markers and cloud")
    start_service: str = Field("/vineprune/start", description="std_srvs/Trigger: start the mission")
    pause_service: str = Field("/vineprune/pause", description="std_srvs/Trigger: pause (a motion under way stops "
                               "where it is)")
    resume_service: str = Field("/vineprune/resume", description="std_srvs/Trigger: resume")
    stop_service: str = Field("/vineprune/stop", description="std_srvs/Trigger: stop (the arm stops smoothly)")
    markers_topic: str = Field(
        "/vineprune/pruning_points", description="visualization_msgs/MarkerArray, one per cut, labelled P.R.O")
    cloud_topic: str = Field(
        "/vineprune/fused_cloud", description="sensor_msgs/PointCloud2 with class_id and instance fields")
    snapshot_topic: str = Field(
        "/vineprune/tree_snapshot", description="std_msgs/String, JSON snapshot of the tree at each tick")
    events_topic: str = Field("/vineprune/events", description="std_msgs/String, one JSON mission event a message")
    status_topic: str = Field(
        "/vineprune/status", description="std_msgs/String (latched), JSON: the mission's state (waiting_for_start, "
        "running, paused, stopping, ended), its step, region and cuts; at status_hz from the node's start, on every change")
    diagnostics_topic: str = Field(
        "/diagnostics", description="diagnostic_msgs/DiagnosticArray at status_hz: the arm, the camera, the shears and "
        "the mission, as diagnostic_aggregator and rqt_robot_monitor read them")
    status_hz: float = Field(1.0, gt=0.0, le=50.0, description="rate of the status and diagnostics messages (Hz)")
    snapshot_every_ticks: int = Field(1, ge=1, le=1000, description="publish a tree snapshot every n ticks")
    autostart: bool = Field(False, description="start at once instead of waiting for the start service")


class SiteSceneConfig(Strict):
    """What the planner knows of the site before perception, in base_link (the vine itself comes from perception)."""

    ground_z_m: float = Field(-0.5, ge=-3.0, le=0.0, description="ground height below base_link (m)")
    wire_from_m: Vec3 | None = Field((0.42, -1.0, 0.4), description="one end of the trellis wire (m); null: no wire")
    wire_to_m: Vec3 = Field((0.42, 1.0, 0.4), description="other end of the trellis wire (m)")
    wire_radius_m: float = Field(0.002, gt=0.0, le=0.05, description="wire radius (m)")
    posts_xy_m: list[tuple[float, float]] = Field(default_factory=list, description="trellis posts (x, y) in base_link (m)")
    post_size_m: float = Field(0.08, gt=0.0, le=0.5, description="post cross-section side (m)")
    post_height_m: float = Field(1.2, gt=0.0, le=3.0, description="post height above the ground (m)")
    platform_center_m: Vec3 | None = Field(
        (-0.1, 0.0, -0.25), description="centre of the platform box the arm stands on (m); null: none")
    platform_size_m: Vec3 = Field((0.6, 0.6, 0.48), description="platform box size (m)")


class KortexApiConfig(Strict):
    """Kinova's Kortex API (the ``kortex_api`` wheel from Kinova's artifactory, not on PyPI), used by backend kortex_api."""

    ip: str = Field("192.168.1.10", description="robot IP (every Gen3 ships with 192.168.1.10)")
    port: int = Field(10000, ge=1, le=65535, description="TCP port of the API")
    username: str = Field("admin", description="API user (factory default admin)")
    password: str = Field("admin", description="API password (factory default admin; change it on the robot)")
    session_timeout_ms: int = Field(60000, ge=1000, le=600000, description="session inactivity timeout (ms)")
    connection_timeout_ms: int = Field(2000, ge=100, le=60000, description="connection inactivity timeout (ms)")
    waypoint_dt_s: float = Field(
        0.1, ge=0.01, le=2.0, description="spacing of the angular waypoints a trajectory becomes (s)")
    feedback_hz: float = Field(40.0, gt=1.0, le=200.0, description="rate of BaseCyclic feedback polling (Hz)")


class Ros2Config(Strict):
    """The robot over ROS 2 Jazzy: ros2_kortex, realsense2_camera, the shears I/O and the vineprune node."""

    network: NetworkConfig = NetworkConfig()
    arm: ArmRosConfig = ArmRosConfig()
    shears: ShearsRosConfig = ShearsRosConfig()
    camera: CameraRosConfig = CameraRosConfig()
    node: MissionNodeConfig = MissionNodeConfig()
    scene: SiteSceneConfig = SiteSceneConfig()
    kortex: KortexApiConfig = KortexApiConfig()

    @classmethod
    def for_sim(cls, domain_id: int | None = None) -> Ros2Config:
        """The configuration the simulated robot nodes are served with: loopback only, truth images on."""
        cfg = cls()
        cfg.network.discovery_range = "localhost"
        cfg.network.domain_id = domain_id
        cfg.camera.truth_class_topic = "/camera/camera/sim/class_ids"
        cfg.camera.truth_instance_topic = "/camera/camera/sim/instance_ids"
        return cfg
