"""ROS 2 Jazzy adapters of the hardware interfaces: the Gen3 through ros2_kortex, the shears on an I/O
service, the D405 through realsense2_camera, ROS time.

``hardware.ros2.config`` imports no ROS package; every other module needs rclpy and the message packages
(PyPI: ``pip install -e '.[ros]'``, or a sourced ROS 2 Jazzy install). Entry point: ``hardware.ros2.robot.connect``.
"""
