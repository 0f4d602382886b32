"""ROS-free core: importable and testable without rclpy or a ROS graph."""
