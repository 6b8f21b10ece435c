<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>apf_bag</name>
  <version>0.1.0</version>
  <description>A rosbag2-compatible MCAP recorder, writer, reader and recovery, and the replay, for any topics.</description>
  <maintainer email="maintainers@apf-quadrotor.dev">APF quadrotor maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>apf_common</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rosidl_runtime_py</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- The mcap Python library (writer, reader) has no rosdep key in Jazzy's index: it is
       installed with pip from requirements.txt (pinned), like the rest of the venv. The
       reader also uses zstandard and lz4 (bounded chunk decompression): they are mcap's
       own requirements and come with it. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
