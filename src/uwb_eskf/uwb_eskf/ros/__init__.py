"""The ROS shell of uwb_eskf: eskf_node."""
