"""What an IMU measures: gravity, the units that drivers and recordings use (to SI), noise densities."""

import math
from dataclasses import dataclass

GRAVITY_M_S2 = 9.80665  # standard gravity (the LSM9DS1's and the BMI088's g)
# Scale factors to SI (UTIL's recordings: g and deg/s; sensor_msgs and lps_driver_node: SI).
ACCEL_UNITS_TO_M_S2 = {"m/s^2": 1.0, "g": GRAVITY_M_S2}
GYRO_UNITS_TO_RAD_S = {"rad/s": 1.0, "deg/s": math.pi / 180.0}


@dataclass(frozen=True)
class ImuNoise:
    """Continuous-time IMU noise densities; the per-step variance is density² · Δt."""

    accel_noise_density: float  # m/s²/√Hz
    gyro_noise_density: float  # rad/s/√Hz
    accel_bias_random_walk: float  # m/s³/√Hz
    gyro_bias_random_walk: float  # rad/s²/√Hz
