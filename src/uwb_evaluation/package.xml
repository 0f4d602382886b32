<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>uwb_evaluation</name>
  <version>0.1.0</version>
  <description>System evaluation: runs of the live graph (recorded flights, emulated deployments, several agents) judged against truth and the placement bound, the HTML report, and the uwb-evaluate CLI.</description>
  <maintainer email="maintainers@uwb-tdoa.org">UWB TDOA maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>uwb_common</exec_depend>
  <exec_depend>uwb_bag</exec_depend>
  <exec_depend>uwb_tdoa_msgs</exec_depend>
  <exec_depend>uwb_eskf</exec_depend>
  <exec_depend>uwb_placement</exec_depend>
  <exec_depend>lps_driver</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- optional: uwb-evaluate on a Dask cluster needs distributed (pip install distributed) -->

  <test_depend>python3-pytest</test_depend>
  <!-- The report's browser test needs Debian's chromium and chromium-driver and selenium: no rosdep
       keys on every platform, so scripts/setup.sh (dash dash test-browser) installs them where tests run. -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
