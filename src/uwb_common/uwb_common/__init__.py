"""Shared pieces of the UWB TDOA stack.

`uwb_common.core` is ROS-free (numpy, PyYAML); `uwb_common.ros` holds the thin rclpy layer;
`uwb_common.testing` is the pytest harness that starts nodes on a private, loopback-only DDS
domain.
"""
