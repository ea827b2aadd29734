"""A pruning station on ROS 2 Jazzy: ros2_kortex's Gen3 bringup (the joint trajectory controller active), the wrist
D405 through realsense2_camera (colour and depth from the depth module at 848x480, depth aligned to colour) and the
vineprune node (``vineprune ros run``) with the robot config and this package's params file.

    ros2 launch vineprune_bringup vineprune.launch.py robot_ip:=192.168.1.10 \\
        config:=/path/to/robot.yaml report:=/path/to/reports/run1

Then start the mission with ``ros2 service call /vineprune/start std_srvs/srv/Trigger``."""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.substitutions import FindPackageShare


def generate_launch_description() -> LaunchDescription:
    robot_ip, config, report = LaunchConfiguration("robot_ip"), LaunchConfiguration("config"), LaunchConfiguration("report")
    params = PathJoinSubstitution([FindPackageShare("vineprune_bringup"), "config", "vineprune.params.yaml"])
    arm = IncludeLaunchDescription(
        PythonLaunchDescriptionSource(PathJoinSubstitution([FindPackageShare("kortex_bringup"), "launch",
                                                            "gen3.launch.py"])),
        launch_arguments={"robot_ip": robot_ip, "dof": "7", "gripper": "", "vision": "false",
                          "launch_rviz": "false"}.items())
    camera = IncludeLaunchDescription(
        PythonLaunchDescriptionSource(PathJoinSubstitution([FindPackageShare("realsense2_camera"), "launch",
                                                            "rs_launch.py"])),
        launch_arguments={"camera_namespace": "camera", "camera_name": "camera", "align_depth.enable": "true",
                          "enable_sync": "true", "depth_module.depth_profile": "848x480x30",
                          "depth_module.color_profile": "848x480x30"}.items())
    node = ExecuteProcess(
        cmd=["vineprune", "ros", "run", "--config", config, "--report", report, "--ros-args", "--params-file", params],
        output="screen", sigterm_timeout="30")  # the SIGINT of a shutdown stops it safely: 30 s to back out
    return LaunchDescription([
        DeclareLaunchArgument("robot_ip", description="the Gen3's IP address"),
        DeclareLaunchArgument("config", description="the robot config (config/robot.yaml of vineprune, measured)"),
        DeclareLaunchArgument("report", description="a new directory for the mission's event log and summary"),
        arm, camera, node])
