"""Truth for tests and emulated agents: smooth motions, the IMU they imply, simulated flights with TDOA."""
