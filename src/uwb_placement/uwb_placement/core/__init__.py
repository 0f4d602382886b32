"""ROS-free core: numpy/scipy only, unit-tested without a ROS graph."""
