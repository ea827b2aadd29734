# The vineprune node's parameters (the ros2 config keys by dotted name; `vineprune ros params` lists them all).
# They override config/robot.yaml's ros2 section; the launch file passes this file with --params-file.
/**/vineprune:
  ros__parameters:
    arm:
      trajectory_topic: /joint_trajectory_controller/joint_trajectory
      joint_states_topic: /joint_states
    camera:
      # realsense-ros 4.55 names the D405's colour color/image_rect_raw (librealsense >= 2.57: color/image_raw)
      color_topic: /camera/camera/color/image_rect_raw
      depth_topic: /camera/camera/aligned_depth_to_color/image_raw
      info_topic: /camera/camera/color/camera_info
    node:
      status_hz: 1.0
