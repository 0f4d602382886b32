"""Is the IMU level, or at rest? Judged over consecutive blocks of samples.

Two questions with different answers on a vehicle whose motors idle on the ground:

- *Quasi-static* (levelling): the block's mean specific force has gravity's magnitude and
  its mean rate is small. Means only, whatever the variance: a Crazyflie idling on the
  ground vibrates at 0.2–0.3 g and 10–20 °/s per sample while its mean is still gravity.
- *At rest* (zero-velocity updates, the gyro bias): quasi-static, and the low-passed signals
  stay constant. The block is cut into `SUB_BLOCKS` parts; at rest their means differ only
  by the noise measured on the block itself (each part's spread / √samples). A vehicle in
  flight, even hovering, corrects its attitude all the time: its part means wander by more.
  Rocking on its legs with the motors idling does too, so that is not rest (the rate is not
  zero there). The floors keep a truly still IMU, whose noise is almost nil, from being
  judged moving by a drift of its means too small to matter.

Measured on the twelve shipped UTIL flights (0.2 s blocks): at-rest blocks on the ground
phase of every flight, none in flight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uwb_common.core.imu import GRAVITY_M_S2
from uwb_eskf.core.durations import STAMP_ROUNDING_S

Vector = tuple[float, float, float]

SUB_BLOCKS = 4
# Sub-block means further apart than this many of their noise std (and the floor) mean
# motion; for white noise the chance of it at rest is below 1e-5 per axis.
WANDER_SIGMAS = 3.0


@dataclass(frozen=True)
class RestLimits:
    """What a block at rest may show: mean rate (rad/s, the gyro bias included), deviation of
    the mean specific force's magnitude from gravity (m/s²), and the floors of how far its
    sub-block means may wander (m/s², rad/s)."""

    max_gyro_rad_s: float
    max_accel_deviation_m_s2: float
    accel_wander_floor_m_s2: float
    gyro_wander_floor_rad_s: float


@dataclass(frozen=True)
class ImuBlock:
    """One block's mean specific force (m/s², body), mean rate (rad/s) and, per axis, how far
    its part means wander (their std) and the noise per sample inside the parts."""

    mean_accel_m_s2: Vector
    mean_gyro_rad_s: Vector
    wander: tuple[float, ...]  # accel x, y, z (m/s²), gyro x, y, z (rad/s)
    noise_std: tuple[float, ...]  # per sample, inside the parts: the vibration and the sensor's noise
    samples_per_part: float

    def quasi_static(self, max_gyro_rad_s: float, max_accel_deviation_m_s2: float) -> bool:
        """Mean rate and mean specific force of a vehicle that is not accelerating or turning."""
        return (_norm(self.mean_gyro_rad_s) <= max_gyro_rad_s
                and abs(_norm(self.mean_accel_m_s2) - GRAVITY_M_S2) <= max_accel_deviation_m_s2)

    def at_rest(self, limits: RestLimits) -> bool:
        """Quasi-static within `limits`, and no sub-block mean wanders beyond its noise."""
        if not self.quasi_static(limits.max_gyro_rad_s, limits.max_accel_deviation_m_s2):
            return False
        floors = (limits.accel_wander_floor_m_s2,) * 3 + (limits.gyro_wander_floor_rad_s,) * 3
        noise_scale = WANDER_SIGMAS / math.sqrt(self.samples_per_part)  # 3 std of a part's mean
        return all(wander <= max(noise_scale * noise, floor)
                   for wander, noise, floor in zip(self.wander, self.noise_std, floors, strict=True))


class ImuBlocks:
    """Cuts the IMU stream into consecutive blocks of `window_s` and summarises each."""

    def __init__(self, window_s: float) -> None:
        self._window_end_s = window_s - STAMP_ROUNDING_S  # durations reaching these close a block, a part
        self._part_end_s = window_s / SUB_BLOCKS - STAMP_ROUNDING_S
        self.clear()

    def clear(self) -> None:
        """Start a new block."""
        self._duration_s = 0.0
        self._parts: list[tuple[int, list[float], list[float]]] = []  # (count, sums (6), squared sums (6))
        self._start_part()

    def _start_part(self) -> None:
        self._part_duration_s = 0.0
        self._count = 0
        self._sums = [0.0] * 6
        self._squares = [0.0] * 6

    def add(self, accel: Vector, gyro: Vector, dt_s: float) -> ImuBlock | None:
        """The block's summary when this sample ends it, else None."""
        self._duration_s += dt_s
        self._part_duration_s += dt_s
        self._count += 1
        ax, ay, az = accel
        wx, wy, wz = gyro
        sums, squares = self._sums, self._squares  # unrolled: this runs for every IMU sample
        sums[0] += ax
        sums[1] += ay
        sums[2] += az
        sums[3] += wx
        sums[4] += wy
        sums[5] += wz
        squares[0] += ax * ax
        squares[1] += ay * ay
        squares[2] += az * az
        squares[3] += wx * wx
        squares[4] += wy * wy
        squares[5] += wz * wz
        if self._part_duration_s >= self._part_end_s or self._duration_s >= self._window_end_s:
            self._parts.append((self._count, sums, squares))
            self._start_part()
        if self._duration_s < self._window_end_s:
            return None
        block = _summary(self._parts)
        self.clear()
        return block


def _summary(parts: list[tuple[int, list[float], list[float]]]) -> ImuBlock:
    total = sum(count for count, _, _ in parts)
    mean, wander, noise_std = [], [], []
    for axis in range(6):
        part_means = [sums[axis] / count for count, sums, _ in parts]
        average = sum(part_means) / len(part_means)
        wander.append(math.sqrt(sum((m - average) ** 2 for m in part_means) / max(len(part_means) - 1, 1)))
        within = sum(max(squares[axis] / count - (sums[axis] / count) ** 2, 0.0)
                     for count, sums, squares in parts) / len(parts)
        noise_std.append(math.sqrt(within))
        mean.append(sum(sums[axis] for _, sums, _ in parts) / total)
    return ImuBlock(tuple(mean[:3]), tuple(mean[3:]), tuple(wander), tuple(noise_std), total / len(parts))


def _norm(vector: Vector) -> float:
    return math.sqrt(vector[0] * vector[0] + vector[1] * vector[1] + vector[2] * vector[2])
