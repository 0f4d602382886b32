<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>uwb_bringup</name>
  <version>0.1.0</version>
  <description>Launch files and the deployment's wiring: the handheld, several agents, the placement service, the handheld's systemd unit.</description>
  <maintainer email="maintainers@uwb-tdoa.org">UWB TDOA maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- what the launch files start, and the params files those packages install -->
  <exec_depend>lps_driver</exec_depend>
  <exec_depend>uwb_common</exec_depend>
  <exec_depend>uwb_eskf</exec_depend>
  <exec_depend>uwb_placement</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
