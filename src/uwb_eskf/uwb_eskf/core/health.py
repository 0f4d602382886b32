"""The live estimator's health as status reports: inputs, estimator, output.

The node tells `HealthMonitor` what arrives and what it publishes (a counter and a time per
call: cheap enough for every IMU sample); every diagnostics period `reports` compares the
period's rates with what is expected, says which input went stale, what the estimator is
doing and why, and how long the outputs took, each as OK/WARN/ERROR with a sentence.

It also decides which outputs a node that has fallen behind real time publishes
(`publish_now`): every sample is still estimated, but of outputs stamped more than
`max_output_lag_s` before the wall clock only one per `1/behind_output_rate_hz` is published,
the newest (a controller is better served by no pose than by a backlog of stale ones), the
rest counted as thinned, and the output report says how far behind the node is. A node on
time may still publish forecasts far ahead of the TDOA it has fused (a TDOA stream that lags:
IMU dead reckoning); the output report gives how far (`forecast_s`), and counts those beyond
`max_output_lag_s`.
Times are monotonic seconds of the host, except stamp ages, which compare a message's stamp
with the host's wall clock and mean something only when the stamps are wall-clock time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from uwb_common.core.status import ERROR, OK, WARN, StatusReport
from uwb_eskf.core.eskf import ErrorState
from uwb_eskf.core.estimator import Phase, UwbImuEstimator
from uwb_eskf.core.records import Counters, RecoveryEvent

# A rate below this share of the expected one is a warning.
RATE_TOLERANCE = 0.8
# Stamp ages beyond this are not latency but another clock (a bag's, sim time).
_PLAUSIBLE_STAMP_AGE_S = 10.0
# Outputs later than these after their IMU stamp are counted (their share bounds a percentile).
LATE_OUTPUT_S = (0.001, 0.003)


@dataclass(frozen=True)
class HealthLimits:
    expected_imu_rate_hz: float
    expected_tdoa_rate_hz: float
    output_rate_hz: float  # publish_rate_hz: the output can be no faster than the IMU
    sensor_timeout_s: float
    max_output_lag_s: float  # outputs stamped further behind the wall clock are thinned
    behind_output_rate_hz: float  # the outputs published while behind


class _Period:
    """What happened since the last report."""

    def __init__(self) -> None:
        self.imu = 0
        self.tdoa = 0
        self.outputs = 0
        self.largest_output_gap_s = 0.0
        self.processing_s: list[float] = []
        self.stamp_age_s: list[float] = []
        self.forecast_s: list[float] = []
        self.thinned = 0
        self.largest_lag_s = 0.0  # of the outputs thinned
        self.recoveries: list[RecoveryEvent] = []  # recorded in the period (Step.recoveries)


class HealthMonitor:
    def __init__(self, limits: HealthLimits, now_s: float, name: str = "eskf_node") -> None:
        """`name` starts every report's name (the node's fully qualified name)."""
        self.limits = limits
        self._name = name
        self._period = _Period()
        self._started_s = self._period_start_s = now_s
        self._last_imu_s = self._last_tdoa_s = None
        # Messages taken from the topics; the estimator counts them once used (the stamp-order history holds some).
        self._received_imu = self._received_tdoa = 0
        self._last_output_s: float | None = None
        self._published = 0
        self._forecasts_beyond_lag = 0
        self._thinned = 0
        self._last_published_behind_s = -math.inf
        self._seen = Counters()  # the estimator's counts at the last report

    def imu_received(self, now_s: float) -> None:
        self._period.imu += 1
        self._received_imu += 1
        self._last_imu_s = now_s

    @property
    def last_imu_received_s(self) -> float | None:
        return self._last_imu_s

    def tdoa_received(self, now_s: float) -> None:
        self._period.tdoa += 1
        self._received_tdoa += 1
        self._last_tdoa_s = now_s

    def publish_now(self, now_s: float, stamp_age_s: float) -> bool:
        """Whether to publish an output whose IMU stamp is `stamp_age_s` behind the wall clock
        (False: thinned, counted). Ages beyond a plausible lag are another clock, never thinned."""
        limits = self.limits
        if not limits.max_output_lag_s < stamp_age_s < _PLAUSIBLE_STAMP_AGE_S:
            return True
        if now_s - self._last_published_behind_s >= 1.0 / limits.behind_output_rate_hz:
            self._last_published_behind_s = now_s
            return True
        period = self._period
        period.thinned += 1
        period.largest_lag_s = max(period.largest_lag_s, stamp_age_s)
        self._thinned += 1
        return False

    def output_published(self, now_s: float, processing_s: float, stamp_age_s: float, forecast_s: float) -> None:
        """One output: `processing_s` from the IMU callback's start to the end of publishing,
        forecast `forecast_s` past the estimator's state (`EstimateOutput.forecast_s`)."""
        period = self._period
        period.outputs += 1
        self._published += 1
        period.forecast_s.append(forecast_s)
        if forecast_s > self.limits.max_output_lag_s:
            self._forecasts_beyond_lag += 1
        if self._last_output_s is not None:
            period.largest_output_gap_s = max(period.largest_output_gap_s, now_s - self._last_output_s)
        self._last_output_s = now_s
        period.processing_s.append(processing_s)
        period.stamp_age_s.append(stamp_age_s)

    def recoveries_recorded(self, events: Sequence[RecoveryEvent]) -> None:
        """Recoveries a Step carried: the estimator report names the period's."""
        self._period.recoveries.extend(events)

    def estimator_replaced(self) -> None:
        """A new estimator (new anchors): its counts start from zero."""
        self._seen = Counters()

    def reports(self, now_s: float, estimator: UwbImuEstimator | None, counters: Counters | None = None, *,
                waiting_for: str = "") -> list[StatusReport]:
        """The period's reports; a new period starts. `counters`: the whole path's (a
        MeasurementRunner's), by default the estimator's snapshot; `waiting_for` says why there
        is no estimator yet (no anchors)."""
        period, duration_s = self._period, max(now_s - self._period_start_s, 1e-9)
        self._period, self._period_start_s = _Period(), now_s
        if counters is None:
            counters = estimator.snapshot() if estimator is not None else Counters()
        seen, self._seen = self._seen, counters
        imu_rate_hz, tdoa_rate_hz = period.imu / duration_s, period.tdoa / duration_s
        return [
            self._imu_report(now_s, imu_rate_hz, counters, seen),
            self._tdoa_report(now_s, tdoa_rate_hz, counters, seen),
            self._estimator_report(estimator, waiting_for, period.recoveries),
            self._output_report(period, duration_s, imu_rate_hz, estimator),
        ]

    # ---------------------------------------------------------------------- inputs
    def _imu_report(self, now_s: float, rate_hz: float, counters: Counters, seen: Counters) -> StatusReport:
        expected = self.limits.expected_imu_rate_hz
        values = {"rate (Hz)": f"{rate_hz:.1f}", "expected rate (Hz)": f"{expected:g}",
                  "received": str(self._received_imu), "samples": str(counters.imu),
                  "non-finite samples": str(counters.imu_non_finite),
                  "duplicate stamps": str(counters.imu_duplicate_stamp),
                  "backwards stamps": str(counters.imu_backwards_stamp), "gaps": str(counters.imu_gaps),
                  "time jumps": str(counters.imu_time_jumps)}
        name = f"{self._name}: imu"
        stale = self._stale_for(now_s, self._last_imu_s)
        if stale is not None:
            return StatusReport(name, ERROR, f"no IMU for {stale:.1f} s: the estimate is not updated", values)
        non_finite = counters.imu_non_finite - seen.imu_non_finite
        jumps = counters.imu_time_jumps - seen.imu_time_jumps
        if jumps:
            return StatusReport(name, WARN, f"{jumps} IMU time jump(s): a looped bag or a reset clock", values)
        if non_finite:
            return StatusReport(name, WARN, f"{non_finite} IMU sample(s) with NaN/Inf skipped", values)
        if rate_hz < RATE_TOLERANCE * expected:
            return StatusReport(name, WARN, f"IMU at {rate_hz:.0f} Hz, expected {expected:g}", values)
        return StatusReport(name, OK, f"IMU at {rate_hz:.0f} Hz", values)

    def _tdoa_report(self, now_s: float, rate_hz: float, counters: Counters, seen: Counters) -> StatusReport:
        expected = self.limits.expected_tdoa_rate_hz
        values = {"rate (Hz)": f"{rate_hz:.1f}", "expected rate (Hz)": f"{expected:g}",
                  "received": str(self._received_tdoa), "measurements": str(counters.tdoa),
                  "accepted": str(counters.tdoa_accepted),
                  "rejected": str(counters.tdoa_rejected), "stale": str(counters.tdoa_stale),
                  "ahead of the IMU": str(counters.tdoa_ahead_of_imu), "duplicates": str(counters.tdoa_duplicate),
                  "non-finite": str(counters.tdoa_non_finite),
                  "IMU or TDOA out of stamp order": str(counters.out_of_stamp_order)}
        values.update({f"rejected {a}-{b}": str(n) for (a, b), n in sorted(counters.pair_rejected.items())})
        values.update({f"unknown anchor {anchor}": str(n)
                       for anchor, n in sorted(counters.tdoa_unknown_anchor.items())})
        name = f"{self._name}: tdoa"
        stale = self._stale_for(now_s, self._last_tdoa_s)
        if stale is not None:
            return StatusReport(name, ERROR, f"no TDOA for {stale:.1f} s: the IMU alone carries the estimate", values)
        unknown = counters.tdoa_unknown_anchor - seen.tdoa_unknown_anchor
        if unknown:
            listing = ", ".join(f"{anchor} ({n}×)" for anchor, n in sorted(unknown.items()))
            return StatusReport(name, WARN, f"TDOA from anchors not in the constellation skipped: {listing}", values)
        if rate_hz < RATE_TOLERANCE * expected:
            return StatusReport(name, WARN, f"TDOA at {rate_hz:.0f} Hz, expected {expected:g}", values)
        rejected = counters.tdoa_rejected - seen.tdoa_rejected
        updates = rejected + counters.tdoa_accepted - seen.tdoa_accepted
        return StatusReport(name, OK, f"TDOA at {rate_hz:.0f} Hz, {rejected} of {updates} rejected by the gate",
                            values)

    def _stale_for(self, now_s: float, last_s: float | None) -> float | None:
        """Seconds since the input was last heard when that exceeds the timeout, else None."""
        since_s = now_s - (self._started_s if last_s is None else last_s)
        return since_s if since_s > self.limits.sensor_timeout_s else None

    # ------------------------------------------------------------------- estimator
    def _estimator_report(self, estimator: UwbImuEstimator | None, waiting_for: str,
                          new: Sequence[RecoveryEvent]) -> StatusReport:
        name = f"{self._name}: estimator"
        if estimator is None:
            return StatusReport(name, WARN, f"not started: {waiting_for}", {"phase": "waiting"})
        recoveries = estimator.recoveries
        values = {"phase": estimator.phase.value, "recoveries": str(len(recoveries)),
                  "zero-velocity updates": str(estimator.counters.zero_velocity_updates)}
        if recoveries:
            last = recoveries[-1]
            values.update({"last recovery at (s)": f"{last.time_s:.3f}", "last recovery cause": last.cause,
                           "last recovery action": last.action})
        if estimator.phase is Phase.TRACKING:
            position = ErrorState.POSITION
            std_m = math.sqrt(max(float(np.trace(estimator.filter.propagated_covariance[position, position])), 0.0))
            values["position std (m)"] = f"{std_m:.3f}"
        if new:
            described = "; ".join(f"at {event.time_s:.2f} s {event.cause}: {event.action}" for event in new[-3:])
            return StatusReport(name, WARN, f"{len(new)} recovery event(s): {described}", values)
        if estimator.phase is Phase.LEVELLING:
            return StatusReport(name, WARN, "levelling: waiting for the IMU to be still to find roll and pitch",
                                values)
        if estimator.phase is Phase.POSITIONING:
            return StatusReport(name, WARN, "positioning: waiting for a multilateration fix that explains the TDOA",
                                values)
        return StatusReport(name, OK, "tracking", values)

    # ---------------------------------------------------------------------- output
    def _output_report(self, period: _Period, duration_s: float, imu_rate_hz: float,
                       estimator: UwbImuEstimator | None) -> StatusReport:
        rate_hz = period.outputs / duration_s
        expected = min(self.limits.output_rate_hz, imu_rate_hz)
        values = {"rate (Hz)": f"{rate_hz:.1f}", "expected rate (Hz)": f"{expected:.1f}",
                  "published": str(self._published), "thinned": str(self._thinned),
                  "forecasts beyond max_output_lag_s": str(self._forecasts_beyond_lag),
                  "largest gap (ms)": f"{1e3 * period.largest_output_gap_s:.2f}"}
        values.update(_latency_values("callback to published", period.processing_s))
        values.update(_latency_values("forecast ahead of the fused TDOA", period.forecast_s))
        ages = [age for age in period.stamp_age_s if abs(age) < _PLAUSIBLE_STAMP_AGE_S]
        if ages:
            values.update(_latency_values("IMU stamp to published", ages))
            values.update({f"published more than {1e3 * late_s:g} ms after the IMU stamp": str(sum(
                age > late_s for age in ages)) for late_s in LATE_OUTPUT_S})
        elif period.stamp_age_s:
            values["IMU stamp to published"] = "stamps are not wall-clock time (a bag's or sim time)"
        name = f"{self._name}: output"
        if estimator is None or estimator.phase is not Phase.TRACKING:
            return StatusReport(name, OK, "no output until the estimator tracks", values)
        if period.thinned:
            return StatusReport(name, WARN, f"{period.largest_lag_s:.2f} s behind real time: outputs thinned "
                                f"({period.thinned} not published)", values)
        if rate_hz < RATE_TOLERANCE * expected:
            return StatusReport(name, WARN, f"odometry at {rate_hz:.0f} Hz, expected {expected:.0f}", values)
        return StatusReport(name, OK, f"odometry at {rate_hz:.0f} Hz", values)


def _latency_values(what: str, latencies_s: list[float]) -> dict[str, str]:
    if not latencies_s:
        return {}
    p50, p99 = np.percentile(latencies_s, [50, 99])
    return {f"{what} p50 (ms)": f"{1e3 * p50:.3f}", f"{what} p99 (ms)": f"{1e3 * p99:.3f}",
            f"{what} max (ms)": f"{1e3 * max(latencies_s):.3f}"}
