"""ROS-free parts of the evaluation: judging a run, routes and their IMU, the report."""
