"""Serial driver for a Bitcraze Loco Positioning node (DWM1000) in sniffer mode and an LSM9DS1 IMU.

Publishes TDOA and IMU topics.
"""
