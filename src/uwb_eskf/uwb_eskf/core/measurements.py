"""The estimator's inputs, as a live node receives them and a replay reads them."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from uwb_eskf.core.eskf import GRAVITY_M_S2

# Scale factors to SI of the IMU units that drivers and recordings use (UTIL: g and deg/s).
ACCEL_UNITS_TO_M_S2 = {"m/s^2": 1.0, "g": GRAVITY_M_S2}
GYRO_UNITS_TO_RAD_S = {"rad/s": 1.0, "deg/s": math.pi / 180.0}


class ImuSample(NamedTuple):
    time_s: float
    accel_m_s2: tuple[float, float, float]  # specific force, body frame
    gyro_rad_s: tuple[float, float, float]  # body frame


class TdoaMeasurement(NamedTuple):
    time_s: float
    anchor_a: int  # reference anchor
    anchor_b: int
    distance_diff_m: float  # ‖t − a_b‖ − ‖t − a_a‖
    variance_m2: float = 0.0  # 0: the configured variance


Measurement = ImuSample | TdoaMeasurement


def in_stamp_order(imu_rows: np.ndarray, tdoa_rows: np.ndarray) -> list[Measurement]:
    """A recording's rows as measurements in stamp order: IMU rows (stamp s, specific force
    m/s² (3), rate rad/s (3)) and TDOA rows (stamp s, anchor a, anchor b, distance diff m,
    variance m²). At equal stamps the IMU sample comes first (stable sort), so it propagates
    before the update, as it would have arrived live."""
    measurements: list[Measurement] = [ImuSample(t, (ax, ay, az), (wx, wy, wz))
                                       for t, ax, ay, az, wx, wy, wz in imu_rows.tolist()]
    measurements.extend(TdoaMeasurement(t, int(a), int(b), d, v) for t, a, b, d, v in tdoa_rows.tolist())
    order = np.argsort(np.concatenate([imu_rows[:, 0], tdoa_rows[:, 0]]), kind="stable")
    return [measurements[index] for index in order.tolist()]
