"""One measurement path for a live node and a replay: feed, and decide when to output.

`MeasurementRunner` takes measurements as they arrive (a replay in the order they were
recorded, `in_arrival_order`; a live node as its callbacks receive them), puts them in stamp
order within the estimator's `history_length_s` (`StampOrder`), hands them to a
`UwbImuEstimator`, and returns a `Step`: an `EstimateOutput` after each IMU sample whenever one
is due at `output_rate_hz`, the TDOA updates made and the recoveries recorded. The node and
`replay` only map a Step to messages or rows; so a flight replayed and the same flight played
into the node give the same estimate, whichever of the node's two subscriptions a loaded
machine serves first.

When the TDOA stream lags, the IMU samples after its newest stamp are held for it. With
`forecast` (a live node), each of them gets its output at once, the state carried over the
held samples (`Forecast`), and the estimator takes them, without outputs, once the TDOA
have passed: the odometry is as fresh as the IMU and the state the replay's. Without (a
replay, or a node asked to wait), the outputs come as the held samples are processed: the
replay's outputs exactly, later by the TDOA's lag.

A late TDOA stream's backlog arrives in bursts (hundreds of TDOA releasing a second of held
IMU): processed as it arrives it would hold the executor for tens of ms and every IMU sample
behind it (measured: 21% of the odometry later than 1 ms with TDOA 0–1 s late). With a
forecast, what is released waits in a backlog, and the estimator takes at most
`BACKLOG_PER_SAMPLE` of it, in stamp order, after each IMU sample that arrives
(`work_off_backlog`, called once the sample's output is out: the updates it makes cost more
than the output); the samples behind the backlog are forecast like the held ones. So a burst is
worked off a few measurements at a time between the IMU's outputs; what is left when the IMU
stops is worked off at once (`work_off_whole_backlog`; `flush` at a recording's end).

The forecast follows the estimator's corrections: each output is the estimator's state, carried
over the samples it has not taken by their integrated motion (`Forecast`), then from one
sample to the next by the filter's step (`DeadReckoning`) until updates change the estimator
again. The state is taken from the estimator again after the sample's output is out
(`work_off_backlog`), so an output costs one step. A forecast starts again only for the gyro
bias it integrated with: once updates have changed the estimator and its start is as old as it
reaches ahead, so about three steps per sample whatever the lag (until 2026-12-21 it restarted,
re-propagating every held sample, once a tenth of its horizon had passed: ten steps per sample
with TDOA 1 s late, two thirds of the node's own work). A restart is built
`FORECAST_STEPS_PER_SAMPLE` samples per arriving sample while the old forecast serves
(measured: a whole second of 1 kHz samples at once held one callback 8 ms), in
`work_off_backlog` too. The estimator's state never depends on it.

Outputs are due on a fixed grid of 1/rate from the first tracked sample, taking the sample
nearest each due time (up to half an IMU interval early): a 420 Hz IMU gives an output after
every sample despite stamp jitter, a 1 kHz IMU one every 2–3 ms at 420 Hz on average. The
output covariance is the filter's as last propagated (`propagated_covariance`), so reading it
changes nothing: the estimate does not depend on the output rate.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections import deque
from collections.abc import Iterable, Iterator, Sequence
from typing import NamedTuple

import numpy as np

from uwb_eskf.core.eskf import STATE_SIZE
from uwb_eskf.core.estimator import Phase, UwbImuEstimator
from uwb_eskf.core.forecast import DeadReckoning, Forecast, ForecastRebuild
from uwb_eskf.core.measurements import ImuSample, Measurement
from uwb_eskf.core.records import Counters, Innovation, RecoveryEvent
from uwb_eskf.core.stamp_order import StampOrder

Vector = tuple[float, float, float]
BACKLOG_PER_SAMPLE = 8  # a 1 kHz IMU with 400 TDOA/s: a backlog of 1,400 worked off in 0.25 s
FORECAST_STEPS_PER_SAMPLE = 24  # ~0.2 ms of steps; a restart 1 s ahead of a 1 kHz IMU built in 42 samples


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
    # How far past the estimator's state the output was forecast (s): the IMU held for a TDOA
    # stream that lags (dead reckoning over it); 0 for the estimator's own.
    forecast_s: float = 0.0

    @property
    def state(self) -> tuple[float, ...]:
        """p (3), v (3), q w-first (4), b_a (3), b_ω (3)."""
        return (*self.position_m, *self.velocity_m_s, *self.quaternion, *self.accel_bias_m_s2,
                *self.gyro_bias_rad_s)


class Step(NamedTuple):
    """What taking a measurement (or working off held ones) led to, each oldest first."""

    outputs: Sequence[EstimateOutput]  # the estimates due
    innovations: Sequence[Innovation]  # every TDOA update made
    recoveries: Sequence[RecoveryEvent]  # recoveries, resets and set poses recorded since the last step


_NOTHING = Step((), (), ())


class MeasurementRunner:
    def __init__(self, estimator: UwbImuEstimator, output_rate_hz: float, forecast: bool = False) -> None:
        if not (output_rate_hz > 0 and math.isfinite(output_rate_hz)):
            raise ValueError(f"output rate must be a finite number > 0 Hz, got {output_rate_hz!r}")
        self.estimator = estimator
        config = estimator.config
        self._order = StampOrder(config.history_length_s)
        self._forecasts = forecast and config.history_length_s > 0
        self._forecast: Forecast | None = None  # the one serving
        self._rebuild: ForecastRebuild | None = None  # the next forecast, being built
        self._rebuild_due_after: ImuSample | None = None  # forecast, its output out: work_off_backlog builds on
        # The estimator's `_updates_key` when the serving forecast, and the one being built, started.
        self._forecast_from: tuple = ()
        self._rebuild_from: tuple = ()
        self._uncarried: list[ImuSample] = []  # forecast samples the forecasts have yet to carry
        self._dead_reckoning: DeadReckoning | None = None  # the outputs' state, from the estimator's at
        self._dead_reckoning_from: tuple = ()  # this `_updates_key`
        self._forecast_samples: deque[ImuSample] = deque()  # held samples whose output was forecast, oldest first
        self._backlog: deque[Measurement] = deque()  # released, not yet processed (forecast only)
        self._shares_due = 0  # IMU samples forecast since work_off_backlog last ran: a share of its work each
        self._period_s = 1.0 / output_rate_hz
        self._next_output_s = -math.inf
        self._last_imu_s: float | None = None
        self._recoveries_stepped = 0  # of the estimator's recoveries, those a Step has carried

    def add(self, measurement: Measurement) -> Step:
        """Take one measurement as it arrives; the outputs due after the samples it released
        (usually none or one; more after the other stream stalled, unless forecast)."""
        released = self._order.push(measurement)
        if not self._forecasts:
            return self._step(self._process(released))
        backlog = self._backlog
        backlog.extend(released)
        if type(measurement) is not ImuSample:
            return self._step(())
        if len(backlog) <= BACKLOG_PER_SAMPLE and released and released[-1] is measurement:
            self._dead_reckoning = None  # it would skip the samples the estimator takes here
            return self._step(self._process(self._take_from_backlog()))  # on time: the estimator's own output
        output = self._forecast_output(measurement)  # held for the TDOA stream, or behind the backlog
        self._shares_due += 1
        return self._step(() if output is None else (output,))

    def _step(self, outputs: Sequence[EstimateOutput]) -> Step:
        """The outputs with what the estimator has recorded since the last step."""
        estimator = self.estimator
        recoveries = estimator.recoveries
        if not estimator.innovations and len(recoveries) == self._recoveries_stepped:
            return Step(outputs, (), ()) if outputs else _NOTHING  # most IMU samples between TDOA
        innovations = estimator.drain_innovations() if estimator.innovations else ()
        new_recoveries = recoveries[self._recoveries_stepped:]
        self._recoveries_stepped = len(recoveries)
        return Step(outputs, innovations, new_recoveries)

    def counters(self) -> Counters:
        """What the estimator and the stamp ordering counted, as of now (a copy)."""
        return dataclasses.replace(self.estimator.snapshot(), out_of_stamp_order=self._order.out_of_stamp_order)

    @property
    def forecasts(self) -> bool:
        """Whether the outputs of held IMU samples are forecast (else they wait for the TDOA)."""
        return self._forecasts

    def may_add_imu_ahead(self) -> bool:
        """Whether an IMU sample may be added before TDOA that have already reached a live node
        (queued behind it, their stamps no older than the newest TDOA added), so that its output
        does not wait behind them: while the IMU leads the TDOA by less than the history less one
        IMU interval (`imu_gap_s`). Further, `StampOrder` would release IMU before those TDOA,
        and they would find the estimator past them."""
        return self._order.imu_lead_s + self.estimator.config.imu_gap_s < self._order.window_s

    def work_off_backlog(self) -> Step:
        """Once the outputs that `add` returned are out (those of every sample waiting, for a
        live node): per IMU sample forecast since the last call, its share of the new forecast's
        steps and of the backlog (none of its own outputs: its samples had theirs)."""
        shares, self._shares_due = self._shares_due, 0
        if not shares:
            return self._step(())
        outputs = self._process(self._take_from_backlog(shares * BACKLOG_PER_SAMPLE))
        sample, self._rebuild_due_after = self._rebuild_due_after, None
        if self._forecast is not None and self.estimator.phase is Phase.TRACKING:
            self._carry_uncarried()
            if self._updates_key() != self._dead_reckoning_from:
                self._refresh_dead_reckoning()  # so that the next output costs one step
            if sample is not None:
                self._advance_rebuild(sample, shares * FORECAST_STEPS_PER_SAMPLE)
        return self._step(outputs)

    def _take_from_backlog(self, count: int = BACKLOG_PER_SAMPLE) -> list[Measurement]:
        backlog = self._backlog
        return [backlog.popleft() for _ in range(min(len(backlog), count))]

    def work_off_whole_backlog(self) -> Step:
        """All of the backlog at once: for when no IMU sample comes to take its share (the IMU
        stopped, a recording ended), so that no output waits behind it."""
        return self._step(self._process(self._whole_backlog()))

    def flush(self) -> Step:
        """Process what the backlog and the history still hold (the end of a recording)."""
        return self._step(self._process(self._whole_backlog()) + self._process(self._order.drain()))

    def _whole_backlog(self) -> list[Measurement]:
        backlog, self._backlog = list(self._backlog), deque()
        self._shares_due = 0
        return backlog

    def run(self, measurements: Iterable[Measurement]) -> Iterator[Step]:
        """The steps of a whole recording (or stream), in order."""
        for measurement in measurements:
            yield self.add(measurement)
            yield self.work_off_backlog()
        yield self.flush()

    def _process(self, measurements: list[Measurement]) -> list[EstimateOutput]:
        outputs = []
        estimator = self.estimator
        for measurement in measurements:
            if type(measurement) is ImuSample:
                estimator.process_imu(measurement)
                # A forecast sample had its output when it arrived (held samples leave in order).
                forecast_samples = self._forecast_samples
                if forecast_samples and forecast_samples[0] is measurement:
                    forecast_samples.popleft()
                else:
                    output = self._output_if_due(measurement, estimator.filter)
                    if output is not None:
                        outputs.append(output)
            else:
                estimator.process_tdoa(measurement)
        return outputs

    def _forecast_output(self, sample: ImuSample) -> EstimateOutput | None:
        """The output due after a sample the estimator has not taken: the estimator's state,
        carried over those it has not."""
        self._forecast_samples.append(sample)
        estimator = self.estimator
        if estimator.phase is not Phase.TRACKING:
            self._drop_forecasts()
            return self._output_if_due(sample, None)
        if self._forecast is not None and self._updates_key()[:2] != self._forecast_from[:2]:
            self._drop_forecasts()  # a reset, a set pose or a recovery: start afresh
        self._uncarried.append(sample)
        dead_reckoning = self._dead_reckoning
        if not (dead_reckoning is not None and self._dead_reckoning_from == self._updates_key()
                and dead_reckoning.advance(sample, estimator.filter) and dead_reckoning.time_s == sample.time_s):
            self._refresh_dead_reckoning()  # none yet, or the estimator changed since (on time)
            dead_reckoning = self._dead_reckoning
            if dead_reckoning is None or dead_reckoning.time_s != sample.time_s:  # it cannot follow (a time jump)
                return self._output_if_due(sample, None)
        self._rebuild_due_after = sample  # a new start, if one is due, once this output is out
        return self._output_if_due(sample, dead_reckoning, sample.time_s - self._state_time_s())

    def _drop_forecasts(self) -> None:
        self._forecast = self._rebuild = self._dead_reckoning = None
        self._uncarried.clear()

    def _carry_uncarried(self) -> None:
        """The forecasts carried over the samples forecast since they last were."""
        for sample in self._uncarried:
            self._forecast.advance(sample)
            if self._rebuild is not None:
                self._rebuild.add(sample)
        self._uncarried.clear()

    def _refresh_dead_reckoning(self) -> None:
        """The outputs' state from the estimator's now, carried by the serving forecast over the
        samples it has not taken (a new forecast, at once, when it has none or cannot)."""
        estimator = self.estimator
        state = None
        if self._forecast is not None:
            self._carry_uncarried()
            state = self._forecast.state_from(estimator.filter, self._state_time_s())
        if state is None:  # none yet, a time jump, or the estimator at a sample it has not carried
            self._uncarried.clear()  # the new forecast starts from what the estimator has not taken
            self._rebuild = self._start_rebuild()
            self._finish_rebuild(math.inf)
            state = self._forecast.state_from(estimator.filter, self._state_time_s())
        self._dead_reckoning = (None if state is None else
                                DeadReckoning(state, self._forecast.time_s, estimator.config.imu_max_gap_s))
        self._dead_reckoning_from = self._updates_key()

    def _advance_rebuild(self, sample: ImuSample, budget: int) -> None:
        """Start a new forecast, for the biases, once updates have changed the estimator since the
        serving one started and that start is as old as the forecast reaches ahead (so that at
        any lag the restarts cost about one step per sample); carry the one being built `budget`
        samples further."""
        if self.estimator.phase is not Phase.TRACKING or self._forecast is None:  # a recovery since the output
            return
        if self._rebuild is None:
            state_time_s = self._state_time_s()
            if (self._updates_key() == self._forecast_from
                    or state_time_s - self._forecast.started_s < sample.time_s - state_time_s):
                return
            self._rebuild = self._start_rebuild()
        self._finish_rebuild(budget)

    def _finish_rebuild(self, budget: float) -> None:
        """Carry the new forecast `budget` more samples; it serves once it has them all."""
        if self._rebuild.step(budget):
            self._forecast, self._rebuild = self._rebuild.forecast, None
            self._forecast_from = self._rebuild_from

    def _start_rebuild(self) -> ForecastRebuild:
        """A forecast from the estimator's state now, over every sample it has not taken."""
        self._rebuild_from = self._updates_key()
        forecast = Forecast(self.estimator.filter, self._state_time_s(), self.estimator.config.imu_max_gap_s)
        return ForecastRebuild(forecast, [m for m in self._not_taken() if type(m) is ImuSample])

    def _state_time_s(self) -> float:
        """The stamp of the estimator's state: its last sample; before any (set_pose on a node
        just started), the first it has not taken."""
        time_s = self.estimator.time_s
        if time_s is None:
            time_s = next(m.time_s for m in self._not_taken() if type(m) is ImuSample)
        return time_s

    def _not_taken(self) -> Iterator[Measurement]:
        """What the estimator has not taken yet, in stamp order: the backlog, then what is held."""
        return itertools.chain(self._backlog, self._order.held)

    def _updates_key(self) -> tuple:
        """Changes whenever something other than IMU propagation changed the estimator's state:
        first a reset or a recovery (set pose included), then an update or a rest update."""
        estimator = self.estimator
        counters = estimator.counters
        return (id(estimator.filter), len(estimator.recoveries), counters.tdoa_accepted,
                counters.zero_velocity_updates)

    def _output_if_due(self, sample: ImuSample, state, forecast_s: float = 0.0) -> EstimateOutput | None:
        """The output of `state` (the filter, or a forecast `forecast_s` past the filter's
        state; None: no state) when one is due after this sample."""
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
                              filt.propagated_covariance[:STATE_SIZE, :STATE_SIZE].copy(), sample.stamp, forecast_s)
