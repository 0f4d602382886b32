"""ROS-free core: the sniffer and IMU logic in plain Python (pyserial for the port), unit-tested without a ROS graph."""
