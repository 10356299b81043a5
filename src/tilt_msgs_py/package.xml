<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tilt_msgs_py</name>
  <version>0.1.0</version>
  <description>numpy to/from message conversions for tilt_interfaces (in the spirit of sensor_msgs_py), ROS-free schemas, and the MCAP run recorder.</description>
  <maintainer email="tiltrotor-surrogate@users.noreply.github.com">tiltrotor surrogate developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>tilt_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- not in rosdistro: these two keys are defined in rosdep/tilt.yaml (pip) -->
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-mcap-ros2-support-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
