"""The attitude before the filter runs: levelled from gravity, then carried by the gyro.

UWB gives no attitude and the IMU gives roll and pitch only while not accelerating: after a
quasi-static block of `still_window_s` (means only: motors idling on the ground vibrate, the
mean is still gravity), roll/pitch come from the mean specific force and yaw from
`initial_yaw_rad` (first time) or the integrated yaw (later blocks); the gyro bias comes from
the mean rate of a block at rest only (a vehicle rocking on its legs has a mean rate that is
not its bias). In between, the gyro integrates the attitude so that tracking can start at
any moment.
"""

from __future__ import annotations

import math

from scipy.spatial.transform import Rotation

from uwb_eskf.core.config import EskfConfig
from uwb_eskf.core.eskf import quaternion_multiply, rotation_vector_to_quaternion
from uwb_eskf.core.still import ImuBlock, ImuBlocks, Vector

Quaternion = tuple[float, float, float, float]  # w-first, body→world


class AttitudeBootstrap:
    def __init__(self, config: EskfConfig) -> None:
        self._initial_yaw_rad = config.initial_yaw_rad
        self._level_limits = (config.still_max_gyro_rad_s, config.still_max_accel_deviation_m_s2)
        self._rest_limits = config.rest_limits()
        self._blocks = ImuBlocks(config.still_window_s)
        self.levelled = False
        self.at_rest = False  # the last complete IMU block was at rest
        self.attitude: Quaternion = (1.0, 0.0, 0.0, 0.0)
        self.gyro_bias_rad_s: Vector = (0.0, 0.0, 0.0)

    def continue_from(self, attitude: Quaternion, gyro_bias_rad_s: Vector) -> None:
        """Carry on from a tracked attitude (the filter stopped, the IMU did not)."""
        self.attitude, self.gyro_bias_rad_s, self.levelled = attitude, gyro_bias_rad_s, True
        self.at_rest = False
        self._blocks.clear()

    def add(self, accel_m_s2: Vector, gyro_rad_s: Vector, dt_s: float) -> None:
        bias = self.gyro_bias_rad_s
        increment = rotation_vector_to_quaternion(*((gyro_rad_s[k] - bias[k]) * dt_s for k in range(3)))
        self.attitude = quaternion_multiply(self.attitude, increment)
        block = self._blocks.add(accel_m_s2, gyro_rad_s, dt_s)
        if block is None:
            return
        self.at_rest = block.at_rest(self._rest_limits)
        if block.quasi_static(*self._level_limits):
            self._level(block)

    def _level(self, block: ImuBlock) -> None:
        if self.levelled:
            yaw = Rotation.from_quat(self.attitude, scalar_first=True).as_euler("ZYX")[0]
        else:
            yaw = self._initial_yaw_rad
        mean_accel = block.mean_accel_m_s2
        roll = math.atan2(mean_accel[1], mean_accel[2])
        pitch = math.atan2(-mean_accel[0], math.hypot(mean_accel[1], mean_accel[2]))
        attitude = Rotation.from_euler("ZYX", (yaw, pitch, roll)).as_quat(canonical=True, scalar_first=True)
        self.attitude = tuple(attitude.tolist())
        if self.at_rest:
            self.gyro_bias_rad_s = block.mean_gyro_rad_s
        self.levelled = True
