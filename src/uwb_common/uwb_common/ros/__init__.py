"""Thin rclpy layer shared by the nodes: parameters, start-up, message conversions."""
