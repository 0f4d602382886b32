"""Is the IMU still? Judged over consecutive blocks of samples, for levelling and for rest."""

from __future__ import annotations

import math

from uwb_eskf.core.eskf import GRAVITY_M_S2

Vector = tuple[float, float, float]


class StillDetector:
    """Judges consecutive IMU blocks of `still_window_s`: still when the mean rate is small
    and the specific force has gravity's magnitude with little spread.

    Block statistics, not per-sample limits: a Crazyflie on the ground with its motors
    spinning vibrates well beyond any per-sample limit while its mean is still gravity.
    """

    def __init__(self, window_s: float, max_gyro_rad_s: float, max_accel_deviation_m_s2: float) -> None:
        self._window_s = window_s
        self._max_gyro = max_gyro_rad_s
        self._max_accel_deviation = max_accel_deviation_m_s2
        self.clear()

    def clear(self) -> None:
        """Start a new block."""
        self._duration_s = 0.0
        self._count = 0
        self._accel_sum = [0.0, 0.0, 0.0]
        self._gyro_sum = [0.0, 0.0, 0.0]
        self._gyro_norm_sum = 0.0
        self._accel_norm_sum = 0.0
        self._accel_norm_square_sum = 0.0

    def add(self, accel: Vector, gyro: Vector, dt_s: float) -> tuple[Vector, Vector] | None:
        """(mean specific force m/s², mean rate rad/s) at the end of a still block, else None."""
        self._duration_s += dt_s
        self._count += 1
        ax, ay, az = accel
        wx, wy, wz = gyro
        squared_norm = ax * ax + ay * ay + az * az
        self._accel_norm_sum += math.sqrt(squared_norm)
        self._accel_norm_square_sum += squared_norm
        self._gyro_norm_sum += math.sqrt(wx * wx + wy * wy + wz * wz)
        sums = self._accel_sum
        sums[0] += ax
        sums[1] += ay
        sums[2] += az
        sums = self._gyro_sum
        sums[0] += wx
        sums[1] += wy
        sums[2] += wz
        if self._duration_s < self._window_s:
            return None
        n = self._count
        mean_accel = tuple(s / n for s in self._accel_sum)
        mean_gyro = tuple(s / n for s in self._gyro_sum)
        mean_norm = self._accel_norm_sum / n
        spread = math.sqrt(max(self._accel_norm_square_sum / n - mean_norm * mean_norm, 0.0))
        still = (self._gyro_norm_sum / n <= self._max_gyro
                 and abs(math.sqrt(sum(a * a for a in mean_accel)) - GRAVITY_M_S2) <= self._max_accel_deviation
                 and spread <= self._max_accel_deviation)
        self.clear()
        return (mean_accel, mean_gyro) if still else None
