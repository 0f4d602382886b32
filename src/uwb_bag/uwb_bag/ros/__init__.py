"""The ROS shell of uwb_bag: the play and record nodes."""
