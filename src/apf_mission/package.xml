<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>apf_mission</name>
  <version>0.1.0</version>
  <description>The mission runner: the planner, controller, simulator and recorder together, flown to the goal and reported.</description>
  <maintainer email="maintainers@apf-quadrotor.dev">APF quadrotor maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>apf_common</exec_depend>
  <exec_depend>apf_world</exec_depend>
  <exec_depend>quad_model</exec_depend>
  <exec_depend>apf_analysis</exec_depend>
  <!-- Run as processes (never imported): the nodes and the recorder of a mission. -->
  <exec_depend>apf_bag</exec_depend>
  <exec_depend>apf_planner</exec_depend>
  <exec_depend>quad_sim</exec_depend>
  <exec_depend>quad_controller</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <!-- launch/mission.launch.py -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- The mcap Python library has no rosdep key in Jazzy's index: it is installed with
       pip from requirements.txt (pinned), like the rest of the venv. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
