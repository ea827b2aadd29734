<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vineprune_bringup</name>
  <version>0.1.0</version>
  <description>Brings up a vineprune pruning station on ROS 2 Jazzy: the Kinova Gen3 (ros2_kortex), the wrist
    RealSense D405 (realsense2_camera) and the vineprune node with its parameters.</description>
  <maintainer email="vineprune@example.org">vineprune</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>

  <exec_depend>kortex_bringup</exec_depend>
  <exec_depend>realsense2_camera</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
