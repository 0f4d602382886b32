"""The evaluation's processes on the ROS graph."""
