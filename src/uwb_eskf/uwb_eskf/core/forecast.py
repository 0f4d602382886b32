"""The odometry ahead of a lagging TDOA stream: the stamp-order state carried over the held IMU.

When the TDOA reach the estimator later than the IMU of the same time (a loaded machine
serves the driver's topic late), the runner holds the IMU samples after the newest TDOA
(`StampOrder`, up to `history_length_s`), so that each lagged TDOA is fused at its place in
stamp order and the samples after it are propagated from the corrected state: the replay's
estimate, whatever the delivery. The odometry must not wait for that: `Forecast` carries the
estimator's state forward over the held samples with the filter's own nominal propagation
(`propagate_nominal`) and starts again from the estimator after updates have changed it.
That is robot_localization's rollback (`smooth_lagged_data`), re-propagating far less often
than once per lagged TDOA, and only the nominal state: a forecast output carries the
covariance as the estimator last propagated it. A new forecast is built a few samples per
arriving sample (`ForecastRebuild`) while the old one serves, so that a second of held IMU is
never propagated within one callback.
"""

from __future__ import annotations

import math

from uwb_eskf.core.eskf import ErrorStateKalmanFilter, propagate_nominal
from uwb_eskf.core.measurements import ImuSample


class Forecast:
    def __init__(self, imu_max_gap_s: float) -> None:
        self._imu_max_gap_s = imu_max_gap_s
        self._filter: ErrorStateKalmanFilter | None = None
        self.time_s = -math.inf  # stamp of the last sample carried; -inf: no forecast
        self.position_m = [0.0, 0.0, 0.0]
        self.velocity_m_s = [0.0, 0.0, 0.0]
        self.quaternion = (1.0, 0.0, 0.0, 0.0)

    def start(self, filt: ErrorStateKalmanFilter, time_s: float) -> None:
        """From the filter's state at `time_s` (its last sample)."""
        self._filter = filt
        self.time_s = time_s
        self.position_m = list(filt.position_m)
        self.velocity_m_s = list(filt.velocity_m_s)
        self.quaternion = filt.quaternion

    def clear(self) -> None:
        """Hold nothing (the state it followed is gone)."""
        self.time_s = -math.inf

    def advance(self, sample: ImuSample) -> bool:
        """Carry the state over one sample; False when it cannot be (a time jump: the
        estimator judges it once released), after which the forecast holds nothing. Samples
        the estimator's input gate would skip (not finite, not after the last) are skipped."""
        dt_s = sample.time_s - self.time_s
        accel, gyro = sample.accel_m_s2, sample.gyro_rad_s
        if not math.isfinite(dt_s + accel[0] + accel[1] + accel[2] + gyro[0] + gyro[1] + gyro[2]) or dt_s <= 0.0:
            return self.time_s > -math.inf
        if dt_s > self._imu_max_gap_s:
            self.time_s = -math.inf
            return False
        filt = self._filter
        self.quaternion = propagate_nominal(self.position_m, self.velocity_m_s, self.quaternion, filt.accel_bias_m_s2,
                                            filt.gyro_bias_rad_s, accel, gyro, dt_s)[0]
        self.time_s = sample.time_s
        return True


class ForecastRebuild:
    """A forecast started from the estimator, carried over `samples` (the IMU it has not taken,
    then those that arrive meanwhile) `budget` samples at a time."""

    def __init__(self, forecast: Forecast, samples: list[ImuSample]) -> None:
        self.forecast = forecast
        self._samples = samples
        self._next = 0

    def add(self, sample: ImuSample) -> None:
        """A sample that arrived after the rebuild started."""
        self._samples.append(sample)

    def step(self, budget: float) -> bool:
        """Carry the forecast over up to `budget` more samples (math.inf: all); True once it has them all."""
        end = int(min(self._next + budget, len(self._samples)))
        for sample in self._samples[self._next:end]:
            self.forecast.advance(sample)
        self._next = end
        return end == len(self._samples)
