"""Bags of the UWB TDOA stack: reading a flight's IMU, TDOA and truth from ROS 1 and ROS 2 bags,
playing them at their log times, recovering damaged MCAP files, writing annotated bags.

The library (this package's top level) never loads rclpy: it reads and writes bags with
rosbags and mcap. It is not a ROS-free `core/`: it takes message definitions from the
installed packages (ament_index), as the project typestore needs uwb_tdoa_msgs' .msg files.
The nodes `play` and `record` are in `ros/`.
"""
