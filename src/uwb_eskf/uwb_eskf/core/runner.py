"""One measurement path for a live node and a replay: feed, and decide when to output.

`MeasurementRunner` takes measurements as they arrive (a replay in the order they were
recorded, `in_arrival_order`; a live node as its callbacks receive them), puts them in stamp
order within the estimator's `history_length_s` (`StampOrder`), hands them to a
`UwbImuEstimator`, and returns an `EstimateOutput` after an IMU sample whenever one is due at
`output_rate_hz`; so a flight replayed and the same flight played into the node give the same
estimate, whichever of the node's two subscriptions a loaded machine serves first.

When the TDOA stream lags, the IMU samples after its newest stamp are held for it. With
`forecast` (a live node), each of them gets its output at once, the state carried over the
held samples (`Forecast`), and the estimator takes them, without outputs, once the TDOA
have passed: the odometry is as fresh as the IMU and the state the replay's. Without (a
replay, or a node asked to wait), the outputs come as the held samples are processed: the
replay's outputs exactly, later by the TDOA's lag.

The forecast starts again from the estimator after every update while it reaches no more
than `FORECAST_EXACT_HORIZON_S` ahead (a TDOA stream on time: the held samples are the few
before the next TDOA). Further ahead, each restart propagates every held sample (measured: a
1 s TDOA lag at 420 Hz IMU cost 0.16 CPU s per s restarting after each update, against 0.02
on time), so it restarts only once its last start is `FORECAST_RESTART_SHARE` of the horizon
old: at most ten samples propagated per sample whatever the lag, and a forecast 1 s ahead
misses at most 0.1 s of corrections. The estimator's state never depends on it.

Outputs are due on a fixed grid of 1/rate from the first tracked sample, taking the sample
nearest each due time (up to half an IMU interval early): a 420 Hz IMU gives an output after
every sample despite stamp jitter, a 1 kHz IMU one every 2–3 ms at 420 Hz on average. The
output covariance is the filter's as last propagated (`propagated_covariance`), so reading it
changes nothing: the estimate does not depend on the output rate.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Iterator
from typing import NamedTuple

import numpy as np

from uwb_eskf.core.eskf import STATE_SIZE
from uwb_eskf.core.estimator import Phase, UwbImuEstimator
from uwb_eskf.core.forecast import Forecast
from uwb_eskf.core.measurements import ImuSample, Measurement
from uwb_eskf.core.stamp_order import StampOrder

Vector = tuple[float, float, float]
FORECAST_EXACT_HORIZON_S = 0.02
FORECAST_RESTART_SHARE = 0.1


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
    def __init__(self, estimator: UwbImuEstimator, output_rate_hz: float, forecast: bool = False) -> None:
        if not (output_rate_hz > 0 and math.isfinite(output_rate_hz)):
            raise ValueError(f"output rate must be a finite number > 0 Hz, got {output_rate_hz!r}")
        self.estimator = estimator
        config = estimator.config
        self._order = StampOrder(config.history_length_s, estimator.counters)
        self._forecast = Forecast(config.imu_max_gap_s) if forecast and config.history_length_s > 0 else None
        self._forecast_from: tuple | None = None  # the estimator's `_updates_key` the forecast started from
        self._forecast_started_s = -math.inf  # the sample stamp it last started from the estimator at
        self._forecast_samples: deque[ImuSample] = deque()  # held samples whose output was forecast, oldest first
        self._period_s = 1.0 / output_rate_hz
        self._next_output_s = -math.inf
        self._last_imu_s: float | None = None

    def add(self, measurement: Measurement) -> list[EstimateOutput]:
        """Take one measurement as it arrives; the outputs due after the samples it released
        (usually none or one; more after the other stream stalled, unless forecast)."""
        released = self._order.push(measurement)
        outputs = self._process(released)
        if self._forecast is not None and type(measurement) is ImuSample and (not released
                                                                             or released[-1] is not measurement):
            output = self._forecast_output(measurement)  # held for the TDOA stream
            if output is not None:
                outputs.append(output)
        return outputs

    def flush(self) -> list[EstimateOutput]:
        """Process what the history still holds (the end of a recording)."""
        return self._process(self._order.drain())

    def run(self, measurements: Iterable[Measurement]) -> Iterator[EstimateOutput]:
        """The outputs of a whole recording (or stream), in order."""
        for measurement in measurements:
            yield from self.add(measurement)
        yield from self.flush()

    def _process(self, measurements: list[Measurement]) -> list[EstimateOutput]:
        outputs = []
        estimator = self.estimator
        for measurement in measurements:
            if type(measurement) is ImuSample:
                estimator.process_imu(measurement.time_s, measurement.accel_m_s2, measurement.gyro_rad_s)
                # A forecast sample had its output when it arrived (held samples leave in order).
                forecast_samples = self._forecast_samples
                if forecast_samples and forecast_samples[0] is measurement:
                    forecast_samples.popleft()
                else:
                    output = self._output_if_due(measurement, estimator.filter)
                    if output is not None:
                        outputs.append(output)
            else:
                estimator.process_tdoa(*measurement)
        return outputs

    def _forecast_output(self, sample: ImuSample) -> EstimateOutput | None:
        """The output due after a held sample, from the state carried over the held ones."""
        self._forecast_samples.append(sample)
        estimator, forecast = self.estimator, self._forecast
        if estimator.phase is not Phase.TRACKING:
            return self._output_if_due(sample, None)
        key = self._updates_key()
        # Before its first sample (set_pose on a node just started) the state is at the first held one.
        state_s = self._order.held[0].time_s if estimator.time_s is None else estimator.time_s
        horizon_s = sample.time_s - state_s
        restart = key != self._forecast_from and (
            horizon_s <= FORECAST_EXACT_HORIZON_S
            or sample.time_s - self._forecast_started_s >= FORECAST_RESTART_SHARE * horizon_s)
        if restart or not forecast.advance(sample):
            forecast.restart(estimator.filter, state_s, self._order.held)
            self._forecast_from, self._forecast_started_s = key, sample.time_s
        return self._output_if_due(sample, forecast if forecast.time_s == sample.time_s else None)

    def _updates_key(self) -> tuple:
        """Changes whenever something other than IMU propagation changed the estimator's state:
        an update, a rest update, a recovery, a reset."""
        estimator = self.estimator
        counters = estimator.counters
        return (id(estimator.filter), counters.tdoa_accepted, counters.zero_velocity_updates,
                len(estimator.recoveries))

    def _output_if_due(self, sample: ImuSample, state) -> EstimateOutput | None:
        """The output of `state` (the filter or a forecast, at the sample; None: no state)
        when one is due after this sample."""
        time_s, gyro = sample.time_s, sample.gyro_rad_s
        previous_s, self._last_imu_s = self._last_imu_s, time_s
        if state is None or self.estimator.phase is not Phase.TRACKING:
            self._next_output_s = -math.inf
            return None
        half_interval_s = 0.5 * (time_s - previous_s) if previous_s is not None and time_s > previous_s else 0.0
        if time_s < self._next_output_s - half_interval_s:
            return None
        # Keep the grid, but never owe a burst of outputs after a gap.
        self._next_output_s = max(self._next_output_s + self._period_s, time_s + 0.5 * self._period_s)
        filt = self.estimator.filter
        bias = filt.gyro_bias_rad_s
        return EstimateOutput(time_s, tuple(state.position_m), tuple(state.velocity_m_s), state.quaternion,
                              tuple(filt.accel_bias_m_s2), tuple(bias),
                              (gyro[0] - bias[0], gyro[1] - bias[1], gyro[2] - bias[2]),
                              filt.propagated_covariance[:STATE_SIZE, :STATE_SIZE].copy(), sample.stamp)
