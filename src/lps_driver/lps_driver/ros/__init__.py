"""Thin rclpy node shells over the core."""
