"""The attitude before the filter runs: levelled from gravity, then carried by the gyro.

UWB gives no attitude and the IMU gives roll and pitch only while still: after a still block
of `still_window_s`, roll/pitch come from the mean specific force, the gyro bias from the mean
rate and yaw from `initial_yaw_rad` (first time) or the integrated yaw (later blocks); in
between, the gyro integrates the attitude so that tracking can start at any moment.
"""

from __future__ import annotations

import math

from scipy.spatial.transform import Rotation

from uwb_eskf.core.config import EskfConfig
from uwb_eskf.core.eskf import quaternion_multiply, rotation_vector_to_quaternion
from uwb_eskf.core.still import StillDetector, Vector

Quaternion = tuple[float, float, float, float]  # w-first, body→world


class AttitudeBootstrap:
    def __init__(self, config: EskfConfig) -> None:
        self._initial_yaw_rad = config.initial_yaw_rad
        self._still = StillDetector(config.still_window_s, config.still_max_gyro_rad_s,
                                    config.still_max_accel_deviation_m_s2)
        self.levelled = False
        self.attitude: Quaternion = (1.0, 0.0, 0.0, 0.0)
        self.gyro_bias_rad_s: Vector = (0.0, 0.0, 0.0)

    def continue_from(self, attitude: Quaternion, gyro_bias_rad_s: Vector) -> None:
        """Carry on from a tracked attitude (the filter stopped, the IMU did not)."""
        self.attitude, self.gyro_bias_rad_s, self.levelled = attitude, gyro_bias_rad_s, True
        self._still.clear()

    def add(self, accel_m_s2: Vector, gyro_rad_s: Vector, dt_s: float) -> None:
        bias = self.gyro_bias_rad_s
        increment = rotation_vector_to_quaternion(*((gyro_rad_s[k] - bias[k]) * dt_s for k in range(3)))
        self.attitude = quaternion_multiply(self.attitude, increment)
        still = self._still.add(accel_m_s2, gyro_rad_s, dt_s)
        if still is not None:
            self._level(*still)

    def _level(self, mean_accel: Vector, mean_gyro: Vector) -> None:
        if self.levelled:
            yaw = Rotation.from_quat(self.attitude, scalar_first=True).as_euler("ZYX")[0]
        else:
            yaw = self._initial_yaw_rad
        roll = math.atan2(mean_accel[1], mean_accel[2])
        pitch = math.atan2(-mean_accel[0], math.hypot(mean_accel[1], mean_accel[2]))
        attitude = Rotation.from_euler("ZYX", (yaw, pitch, roll)).as_quat(canonical=True, scalar_first=True)
        self.attitude = tuple(attitude.tolist())
        self.gyro_bias_rad_s = mean_gyro
        self.levelled = True
