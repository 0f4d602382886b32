"""One measurement path for a live node and a replay: feed, and decide when to output.

`MeasurementRunner` takes measurements as they arrive (a replay in the order they were
recorded, `in_arrival_order`; a live node as its callbacks receive them), puts them in stamp
order within the estimator's `reorder_window_s` (`StampOrder`), hands them to a
`UwbImuEstimator`, and returns an `EstimateOutput` after an IMU sample whenever one is due at
`output_rate_hz`; so a flight replayed and the same flight played into the node give the same
estimate, whichever of the node's two subscriptions a loaded machine serves first.

Outputs are due on a fixed grid of 1/rate from the first tracked sample, taking the sample
nearest each due time (up to half an IMU interval early): a 420 Hz IMU gives an output after
every sample despite stamp jitter, a 1 kHz IMU one every 2–3 ms at 420 Hz on average. The
output covariance is the filter's as last propagated (`propagated_covariance`), so reading it
changes nothing: the estimate does not depend on the output rate.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from typing import NamedTuple

import numpy as np

from uwb_eskf.core.eskf import STATE_SIZE
from uwb_eskf.core.estimator import Phase, UwbImuEstimator
from uwb_eskf.core.measurements import ImuSample, Measurement
from uwb_eskf.core.stamp_order import StampOrder

Vector = tuple[float, float, float]


class EstimateOutput(NamedTuple):
    time_s: float  # stamp of the IMU sample the output follows
    position_m: Vector  # IMU (body) origin, world frame
    velocity_m_s: Vector  # world frame
    quaternion: tuple[float, float, float, float]  # w-first, body→world
    accel_bias_m_s2: Vector
    gyro_bias_rad_s: Vector
    rate_rad_s: Vector  # the sample's rate less the gyro bias, body frame
    covariance: np.ndarray  # (15, 15) error covariance of δp, δv, δθ (local), δb_a, δb_ω: a copy
    stamp: tuple[int, int] | None = None  # the sample's own `ImuSample.stamp`, unchanged

    @property
    def state(self) -> tuple[float, ...]:
        """p (3), v (3), q w-first (4), b_a (3), b_ω (3)."""
        return (*self.position_m, *self.velocity_m_s, *self.quaternion, *self.accel_bias_m_s2,
                *self.gyro_bias_rad_s)


class MeasurementRunner:
    def __init__(self, estimator: UwbImuEstimator, output_rate_hz: float) -> None:
        if not (output_rate_hz > 0 and math.isfinite(output_rate_hz)):
            raise ValueError(f"output rate must be a finite number > 0 Hz, got {output_rate_hz!r}")
        self.estimator = estimator
        self._order = StampOrder(estimator.config.reorder_window_s, estimator.counters)
        self._period_s = 1.0 / output_rate_hz
        self._next_output_s = -math.inf
        self._last_imu_s: float | None = None

    def add(self, measurement: Measurement) -> list[EstimateOutput]:
        """Take one measurement as it arrives; the outputs due after the samples it released
        (usually none or one; more after the other stream stalled)."""
        return self._process(self._order.push(measurement))

    def flush(self) -> list[EstimateOutput]:
        """Process what the reorder window still holds (the end of a recording)."""
        return self._process(self._order.drain())

    def run(self, measurements: Iterable[Measurement]) -> Iterator[EstimateOutput]:
        """The outputs of a whole recording (or stream), in order."""
        for measurement in measurements:
            yield from self.add(measurement)
        yield from self.flush()

    def _process(self, measurements: list[Measurement]) -> list[EstimateOutput]:
        outputs = []
        for measurement in measurements:
            if type(measurement) is ImuSample:
                output = self._propagate(measurement)
                if output is not None:
                    outputs.append(output)
            else:
                self.estimator.process_tdoa(*measurement)
        return outputs

    def _propagate(self, sample: ImuSample) -> EstimateOutput | None:
        """Propagate; the estimate when an output is due after this sample, else None."""
        estimator = self.estimator
        time_s, gyro = sample.time_s, sample.gyro_rad_s
        estimator.process_imu(time_s, sample.accel_m_s2, gyro)
        previous_s, self._last_imu_s = self._last_imu_s, time_s
        if estimator.phase is not Phase.TRACKING:
            self._next_output_s = -math.inf
            return None
        half_interval_s = 0.5 * (time_s - previous_s) if previous_s is not None and time_s > previous_s else 0.0
        if time_s < self._next_output_s - half_interval_s:
            return None
        # Keep the grid, but never owe a burst of outputs after a gap.
        self._next_output_s = max(self._next_output_s + self._period_s, time_s + 0.5 * self._period_s)
        filt = estimator.filter
        bias = filt.gyro_bias_rad_s
        return EstimateOutput(time_s, tuple(filt.position_m), tuple(filt.velocity_m_s), filt.quaternion,
                              tuple(filt.accel_bias_m_s2), tuple(bias),
                              (gyro[0] - bias[0], gyro[1] - bias[1], gyro[2] - bias[2]),
                              filt.propagated_covariance[:STATE_SIZE, :STATE_SIZE].copy(), sample.stamp)
