"""Input checks before anything reaches the filter: bad input is counted, never raised.

Non-finite values, unknown anchors, repeated messages, duplicated, backwards, stale or
future stamps are counted in `Counters` and skipped; an IMU gap longer than `imu_max_gap_s`
(either way: an outage, a looped bag, a reset clock) is reported as a time jump.
"""

from __future__ import annotations

import enum
import math

from uwb_common.core.anchors import AnchorConstellation
from uwb_eskf.core.config import EskfConfig
from uwb_eskf.core.measurements import TdoaMeasurement
from uwb_eskf.core.records import Counters

Position = tuple[float, float, float]


class ImuVerdict(enum.Enum):
    FIRST = "first"  # the first sample: a time base, nothing to propagate over
    USE = "use"
    SKIP = "skip"
    TIME_JUMP = "time jump"


class InputGate:
    def __init__(self, config: EskfConfig, anchors: AnchorConstellation, counters: Counters) -> None:
        self._config = config
        self._counters = counters
        self.anchor_position: dict[int, Position] = {
            i: tuple(float(c) for c in anchors.position_m(i)) for i in anchors.ids}
        self.last_imu_s: float | None = None
        self._last_tdoa: TdoaMeasurement | None = None

    def check_imu(self, time_s: float, accel_m_s2, gyro_rad_s) -> tuple[ImuVerdict, float]:
        """(verdict, Δt since the last used sample in s; 0 unless USE or TIME_JUMP)."""
        counters = self._counters
        counters.imu += 1
        # One sum is finite exactly when every term is (barring overflow of absurd values).
        if not math.isfinite(time_s + accel_m_s2[0] + accel_m_s2[1] + accel_m_s2[2]
                             + gyro_rad_s[0] + gyro_rad_s[1] + gyro_rad_s[2]):
            counters.imu_non_finite += 1
            return ImuVerdict.SKIP, 0.0
        last = self.last_imu_s
        if last is None:
            self.last_imu_s = time_s
            return ImuVerdict.FIRST, 0.0
        dt_s = time_s - last
        if abs(dt_s) > self._config.imu_max_gap_s:
            counters.imu_time_jumps += 1
            self.last_imu_s = time_s
            self._last_tdoa = None
            return ImuVerdict.TIME_JUMP, dt_s
        if dt_s <= 0.0:
            if dt_s == 0.0:
                counters.imu_duplicate_stamp += 1
            else:
                counters.imu_backwards_stamp += 1
            return ImuVerdict.SKIP, 0.0
        self.last_imu_s = time_s
        if dt_s > self._config.imu_gap_s:
            counters.imu_gaps += 1
        return ImuVerdict.USE, dt_s

    def check_tdoa(self, measurement: TdoaMeasurement) -> tuple[Position, Position] | None:
        """The two anchors' positions when the measurement is usable, else None (counted)."""
        counters = self._counters
        counters.tdoa += 1
        time_s, anchor_a, anchor_b, distance_diff_m, variance_m2 = measurement
        if not math.isfinite(time_s + distance_diff_m) or math.isnan(variance_m2):
            counters.tdoa_non_finite += 1
            return None
        position_a = self.anchor_position.get(anchor_a)
        position_b = self.anchor_position.get(anchor_b)
        if position_a is None or position_b is None:
            for anchor, position in ((anchor_a, position_a), (anchor_b, position_b)):
                if position is None:
                    counters.tdoa_unknown_anchor[anchor] += 1
            return None
        if anchor_a == anchor_b:
            counters.tdoa_same_anchor += 1
            return None
        max_lag_s = self._config.tdoa_max_lag_s
        if self.last_imu_s is None or time_s < self.last_imu_s - max_lag_s:
            counters.tdoa_stale += 1
            return None
        if time_s > self.last_imu_s + max_lag_s:
            counters.tdoa_ahead_of_imu += 1  # no IMU to carry the state there yet (or a clock apart)
            return None
        if measurement == self._last_tdoa:
            counters.tdoa_duplicate += 1  # fusing a repeated message would count its information twice
            return None
        self._last_tdoa = measurement
        return position_a, position_b
