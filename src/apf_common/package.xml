<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>apf_common</name>
  <version>0.1.0</version>
  <description>Shared ROS 2 plumbing for the APF quadrotor stack: topic names, QoS profiles, declared parameters with ranges, and the node entry point.</description>
  <maintainer email="maintainers@apf-quadrotor.dev">APF quadrotor maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <test_depend>diagnostic_msgs</test_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
