"""Error-state Kalman filter fusing UWB TDOA and IMU, and offline replay of recorded flights."""
