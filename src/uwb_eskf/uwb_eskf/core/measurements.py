"""The estimator's inputs, as a live node receives them and a replay reads them."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class ImuSample(NamedTuple):
    time_s: float
    accel_m_s2: tuple[float, float, float]  # specific force, body frame
    gyro_rad_s: tuple[float, float, float]  # body frame
    stamp: tuple[int, int] | None = None  # (sec, nanosec) as a message carried it, for the output's stamp


class TdoaMeasurement(NamedTuple):
    time_s: float
    anchor_a: int  # reference anchor
    anchor_b: int
    distance_diff_m: float  # ‖t − a_b‖ − ‖t − a_a‖
    variance_m2: float = 0.0  # 0: the configured variance


Measurement = ImuSample | TdoaMeasurement


def recorded_stream(imu_rows: np.ndarray, tdoa_rows: np.ndarray, imu_arrival_ns: np.ndarray | None = None,
                    tdoa_arrival_ns: np.ndarray | None = None) -> list[tuple[int, Measurement]]:
    """A recording's rows as (arrival ns, measurement) in the order they arrived: IMU rows
    (stamp s, specific force m/s² (3), rate rad/s (3)) and TDOA rows (stamp s, anchor a,
    anchor b, distance diff m, variance m²), ordered by their arrival (log) times, or by their
    stamps when there are none (a simulated flight). A live node sees the same order, stamps
    that jump back included. At equal times the IMU sample comes first (stable sort), so it
    propagates before the update."""
    measurements: list[Measurement] = [ImuSample(t, (ax, ay, az), (wx, wy, wz))
                                       for t, ax, ay, az, wx, wy, wz in imu_rows.tolist()]
    measurements.extend(TdoaMeasurement(t, int(a), int(b), d, v) for t, a, b, d, v in tdoa_rows.tolist())
    if imu_arrival_ns is None or tdoa_arrival_ns is None:
        arrivals_ns = np.round(np.concatenate([imu_rows[:, 0], tdoa_rows[:, 0]]) * 1e9).astype(np.int64)
    else:
        arrivals_ns = np.concatenate([imu_arrival_ns, tdoa_arrival_ns]).astype(np.int64)
    order = np.argsort(arrivals_ns, kind="stable")
    return list(zip(arrivals_ns[order].tolist(), [measurements[index] for index in order.tolist()], strict=True))


def in_arrival_order(imu_rows: np.ndarray, tdoa_rows: np.ndarray, imu_arrival_ns: np.ndarray | None = None,
                     tdoa_arrival_ns: np.ndarray | None = None) -> list[Measurement]:
    """The measurements of `recorded_stream`, without their arrival times."""
    return [measurement for _, measurement in recorded_stream(imu_rows, tdoa_rows, imu_arrival_ns, tdoa_arrival_ns)]
