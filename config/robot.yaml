# vineprune on the real robot: a Kinova Gen3 7-DoF driven by Kinova's ros2_kortex, a RealSense D405 on the
# wrist driven by realsense2_camera, and the electric shears on an I/O line behind a std_srvs/SetBool service.
#
#   vineprune ros run --config config/robot.yaml
#
# Every section of config/default.yaml may appear here too (robot, planning, perception, mission); what is
# left out keeps its default. The `ros2` section below is what the ROS 2 adapters read (model:
# hardware/ros2/config.py, every key with its unit there). Validate the file with
#   python -c "from mission.ros_mission import load_robot_config; load_robot_config('config/robot.yaml')"
# See docs/ros2.md for the launch commands that go with it.

robot:
  hand_eye:  # camera_color_optical_frame in end_effector_link: replace with your hand-eye calibration
    xyz_m: [0.0, -0.065, 0.06]  # translation (m)
    rpy_rad: [0.0, 0.0, 0.0]  # roll, pitch, yaw (rad), URDF convention
  shears:
    actuation_s: 0.4  # time to close or open the blades (s)

mission:
  tick_s: 0.05  # time between ticks of the tree (s)
  timeout_s: 1200.0  # robot time after which the mission is stopped (s)

ros2:
  network:
    domain_id: null  # ROS_DOMAIN_ID of ros2_kortex and realsense2_camera (null: the environment's)
    discovery_range: system_default  # localhost when everything runs on the robot PC; subnet for a camera PC
    rmw_implementation: null  # null: the environment's (the PyPI wheels ship rmw_fastrtps_cpp)

  arm:
    backend: ros2_control  # ros2_control: ros2_kortex's controllers; kortex_api: Kinova's Python API, no ROS
    joint_names: [joint_1, joint_2, joint_3, joint_4, joint_5, joint_6, joint_7]  # add the tf_prefix if you use one
    interface: auto  # auto: FollowJointTrajectory action where control_msgs imports, else the topic
    trajectory_topic: /joint_trajectory_controller/joint_trajectory  # trajectory_msgs/JointTrajectory
    action_name: /joint_trajectory_controller/follow_joint_trajectory  # control_msgs FollowJointTrajectory
    joint_states_topic: /joint_states  # sensor_msgs/JointState (joint_state_broadcaster, 100 Hz)
    estop_topic: /vineprune/estop  # std_msgs/Bool, true while engaged: publish it from your safety I/O (null: none)
    fault_topic: /fault_controller/internal_fault  # ros2_kortex's fault flag (needs example_interfaces)
    fault_topic_type: example_interfaces/msg/Bool
    following_error_deg: 5.0  # abort when a joint lags its command by more (deg): Kinova's actuator default
    goal_tolerance_rad: 0.005  # final error to report success (rad): ros_kortex's goal tolerance
    goal_time_tolerance_s: 0.5  # time after the trajectory's end to get there (s): ros_kortex's default
    stopped_velocity_rad_s: 0.01  # below this every joint counts as at rest (rad/s)
    start_tolerance_rad: 0.02  # a trajectory must start this close to the measured position (rad)
    joint_state_timeout_s: 0.25  # no joint state for this long: motion aborted, arm in fault (s)
    start_on_arrival: true  # motions from rest go with stamp 0 and are timed from the first measured motion
    anchor_window_s: 0.2  # ... which must come within this (s)
    stamp_stops: true  # stops carry their send time (the controller drops what latency made past)
    point_stride: 1  # send every n-th 10 ms sample (1: all; JTC splines between them)
    wrapped_joints: [joint_1, joint_3, joint_5, joint_7]  # ros2_kortex reports these in [-pi, pi]
    monitor_rate_hz: 50.0  # rate of the lost-joint-state check (Hz)
    ready_timeout_s: 30.0  # wait this long for joint states and the controller at start-up (s)

  shears:
    interface: service  # service: std_srvs/SetBool; topic: std_msgs/Bool command + state
    service: /shears/set_closed  # data true closes, false opens; success false with a reason (e.g. jammed)
    command_topic: /shears/command  # std_msgs/Bool (interface topic)
    state_topic: /shears/closed  # std_msgs/Bool, true when closed (null: none; required by interface topic)
    timeout_s: 2.0  # no answer / no state change within this: shears fault "timeout" (s)
    settle_s: 0.0  # 0 when the service answers once the blades finished; else their travel time (s)

  camera:
    color_topic: /camera/camera/color/image_rect_raw  # rgb8 (or bgr8); the D405 with librealsense >= 2.57: color/image_raw
    depth_topic: /camera/camera/aligned_depth_to_color/image_raw  # 16UC1 (mm) or 32FC1 (m)
    info_topic: /camera/camera/color/camera_info  # its plumb_bob distortion is taken out of the frames
    depth_info_topic: /camera/camera/aligned_depth_to_color/camera_info  # published by the simulator; not read
    truth_class_topic: null  # simulator only
    truth_instance_topic: null  # simulator only
    reliability: reliable  # realsense2_camera's default image_qos (SYSTEM_DEFAULT) is reliable
    depth_unit_m: 0.001  # metres per 16UC1 unit (RealSense: 1 mm)
    min_depth_m: 0.07  # D405: closest useful depth (m)
    max_depth_m: 1.5  # farther depth is dropped (m)
    pair_tolerance_s: 0.005  # colour and depth this close in stamp form one frame (s)
    max_age_s: 0.5  # older frames are stale (s)
    capture_wait_s: 0.3  # capture() waits at least this long for a new frame (s)
    capture_wait_periods: 2.5  # ... and at least this many measured frame periods (frames slower than 30 Hz)
    capture_wait_max_s: 3.0  # ... but never longer (s)
    fresh_frames: true  # capture() returns a frame taken after the call
    pose_timeout_s: 0.1  # wait for joint states to cover a frame's stamp (s)
    pose_max_gap_s: 0.05  # joint states around a frame stamp may be this far apart (s)

  node:
    node_name: vineprune
    frame_id: base_link
    start_service: /vineprune/start  # std_srvs/Trigger
    pause_service: /vineprune/pause
    resume_service: /vineprune/resume
    stop_service: /vineprune/stop
    markers_topic: /vineprune/pruning_points  # visualization_msgs/MarkerArray, labels P.R.O
    cloud_topic: /vineprune/fused_cloud  # sensor_msgs/PointCloud2: x y z instance region class_id
    snapshot_topic: /vineprune/tree_snapshot  # std_msgs/String, JSON per tick
    events_topic: /vineprune/events  # std_msgs/String, JSON per mission event
    snapshot_every_ticks: 1
    autostart: false  # wait for the start service

  scene:  # what the planner knows of the site before perception, in base_link: measure it on your platform
    ground_z_m: -0.5  # ground below base_link (m)
    wire_from_m: [0.42, -1.0, 0.4]  # trellis wire, one end (m); null: no wire
    wire_to_m: [0.42, 1.0, 0.4]  # ... the other end (m)
    wire_radius_m: 0.002
    posts_xy_m: []  # trellis posts within reach, [x, y] each (m)
    post_size_m: 0.08
    post_height_m: 1.2
    platform_center_m: [-0.1, 0.0, -0.25]  # the box the arm stands on (m); null: none
    platform_size_m: [0.6, 0.6, 0.48]

  kortex:  # only for arm.backend: kortex_api (Kinova's wheel, not on PyPI: see docs/ros2.md)
    ip: 192.168.1.10  # every Gen3 ships with this address
    port: 10000
    username: admin  # factory default: change it on the robot and here
    password: admin
    session_timeout_ms: 60000
    connection_timeout_ms: 2000
    waypoint_dt_s: 0.1  # one angular waypoint every 0.1 s of the trajectory
    feedback_hz: 40.0
