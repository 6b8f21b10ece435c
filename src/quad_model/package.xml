<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>quad_model</name>
  <version>0.1.0</version>
  <description>The vehicle model shared by every package: rotations and the Z-X-Y Euler convention, vehicle parameters with the rotor geometry as data, the rotor mixer and its inverse.</description>
  <maintainer email="maintainers@apf-quadrotor.dev">APF quadrotor maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>apf_common</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
