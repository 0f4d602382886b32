<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>lps_driver</name>
  <version>0.1.0</version>
  <description>Serial driver for a Bitcraze Loco Positioning node (DWM1000) in sniffer mode and an LSM9DS1 IMU: publishes TDOA and IMU.</description>
  <maintainer email="maintainers@uwb-tdoa.org">UWB TDOA maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>uwb_common</exec_depend>
  <exec_depend>uwb_tdoa_msgs</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>python3-smbus2-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
