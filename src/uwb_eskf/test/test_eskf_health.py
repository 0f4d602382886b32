"""The live node's health reports: each condition gets its level and a sentence a person reads."""

import math

import pytest

from uwb_common.core.status import ERROR, OK, WARN
from uwb_common.simulation.flight import FlightPlan
from uwb_eskf.core.estimator import Phase, UwbImuEstimator
from uwb_eskf.core.health import HealthLimits, HealthMonitor
from uwb_eskf.core.measurements import ImuSample, TdoaMeasurement

LIMITS = HealthLimits(expected_imu_rate_hz=420.0, expected_tdoa_rate_hz=100.0, output_rate_hz=420.0,
                      sensor_timeout_s=2.0, max_output_lag_s=0.25, behind_output_rate_hz=10.0)


def feed_inputs(monitor, start_s, duration_s, imu_rate_hz=420.0, tdoa_rate_hz=100.0):
    """Inputs arriving at the given rates over [start_s, start_s + duration_s)."""
    for k in range(int(duration_s * imu_rate_hz)):
        monitor.imu_received(start_s + k / imu_rate_hz)
    for k in range(int(duration_s * tdoa_rate_hz)):
        monitor.tdoa_received(start_s + k / tdoa_rate_hz)


def report(reports, part):
    (found,) = [r for r in reports if r.name == f"eskf_node: {part}"]
    return found


@pytest.fixture
def tracking_estimator(config, anchors, simulate, feed):
    estimator = UwbImuEstimator(config, anchors)
    feed(estimator, simulate(3, plan=FlightPlan(duration_s=5.0, hold_s=1.0)))
    assert estimator.phase is Phase.TRACKING
    return estimator


def test_inputs_at_their_expected_rates_are_ok(tracking_estimator):
    monitor = HealthMonitor(LIMITS, 0.0)
    feed_inputs(monitor, 0.0, 1.0)
    reports = monitor.reports(1.0, tracking_estimator)
    assert report(reports, "imu").level == OK and report(reports, "imu").message == "IMU at 420 Hz"
    assert report(reports, "tdoa").level == OK


def test_a_slow_imu_is_a_warning_with_both_rates(tracking_estimator):
    monitor = HealthMonitor(LIMITS, 0.0)
    feed_inputs(monitor, 0.0, 1.0, imu_rate_hz=210.0)
    imu = report(monitor.reports(1.0, tracking_estimator), "imu")
    assert imu.level == WARN and imu.message == "IMU at 210 Hz, expected 420"


def test_a_slow_tdoa_stream_is_a_warning(tracking_estimator):
    monitor = HealthMonitor(LIMITS, 0.0)
    feed_inputs(monitor, 0.0, 1.0, tdoa_rate_hz=30.0)
    tdoa = report(monitor.reports(1.0, tracking_estimator), "tdoa")
    assert tdoa.level == WARN and tdoa.message == "TDOA at 30 Hz, expected 100"


def test_tdoa_unheard_for_the_sensor_timeout_is_an_error(tracking_estimator):
    monitor = HealthMonitor(LIMITS, 0.0)
    feed_inputs(monitor, 0.0, 1.0)
    monitor.reports(1.0, tracking_estimator)
    feed_inputs(monitor, 1.0, 2.0, tdoa_rate_hz=0.0)
    tdoa = report(monitor.reports(3.0, tracking_estimator), "tdoa")
    assert tdoa.level == ERROR and tdoa.message.startswith("no TDOA for 2.0 s")


def test_an_input_never_heard_is_stale_from_the_start(tracking_estimator):
    monitor = HealthMonitor(LIMITS, 0.0)
    imu = report(monitor.reports(2.5, tracking_estimator), "imu")
    assert imu.level == ERROR and imu.message.startswith("no IMU for 2.5 s")


def test_non_finite_imu_samples_are_reported_as_skipped(tracking_estimator):
    monitor = HealthMonitor(LIMITS, 0.0)
    feed_inputs(monitor, 0.0, 1.0)
    t = tracking_estimator.time_s
    tracking_estimator.process_imu(ImuSample(t + 0.001, (math.nan, 0.0, 9.8), (0.0, 0.0, 0.0)))
    imu = report(monitor.reports(1.0, tracking_estimator), "imu")
    assert imu.level == WARN and imu.message == "1 IMU sample(s) with NaN/Inf skipped"
    assert imu.values["non-finite samples"] == "1"


def test_tdoa_from_unknown_anchors_is_reported_by_anchor_once(tracking_estimator):
    monitor = HealthMonitor(LIMITS, 0.0)
    feed_inputs(monitor, 0.0, 1.0)
    t = tracking_estimator.time_s
    for _ in range(3):
        tracking_estimator.process_tdoa(TdoaMeasurement(t, 0, 42, 0.5))
    tdoa = report(monitor.reports(1.0, tracking_estimator), "tdoa")
    assert tdoa.level == WARN and "anchors not in the constellation skipped: 42 (3×)" in tdoa.message
    feed_inputs(monitor, 1.0, 1.0)
    assert report(monitor.reports(2.0, tracking_estimator), "tdoa").level == OK  # nothing new


def test_rejections_are_counted_per_anchor_pair(tracking_estimator):
    tdoa = report(HealthMonitor(LIMITS, 0.0).reports(0.5, tracking_estimator), "tdoa")
    rejected = {key: value for key, value in tdoa.values.items() if key.startswith("rejected ")}
    assert sum(map(int, rejected.values())) == tracking_estimator.counters.tdoa_rejected


def test_a_recovery_is_reported_with_its_cause_and_action(tracking_estimator):
    monitor = HealthMonitor(LIMITS, 0.0)
    tracking_estimator.reset("reset service called")
    monitor.recoveries_recorded(tracking_estimator.recoveries[-1:])  # as the node passes on a Step's
    estimator = report(monitor.reports(1.0, tracking_estimator), "estimator")
    assert estimator.level == WARN and "reset service called: estimator reset" in estimator.message
    assert estimator.values["last recovery cause"] == "reset service called"


def test_phases_before_tracking_say_what_the_estimator_waits_for(config, anchors):
    estimator = UwbImuEstimator(config, anchors)
    levelling = report(HealthMonitor(LIMITS, 0.0).reports(1.0, estimator), "estimator")
    assert levelling.level == WARN and levelling.message.startswith("levelling: waiting for the IMU to be still")


def test_without_an_estimator_the_report_says_why(config):
    estimator = report(HealthMonitor(LIMITS, 0.0).reports(1.0, None, waiting_for="no anchors yet"), "estimator")
    assert estimator.level == WARN and estimator.message == "not started: no anchors yet"


def test_a_slow_output_is_a_warning_with_latencies(tracking_estimator):
    monitor = HealthMonitor(LIMITS, 0.0)
    feed_inputs(monitor, 0.0, 1.0)
    for k in range(200):
        monitor.output_published(k / 200.0, 0.0004, 0.001, 0.0)
    output = report(monitor.reports(1.0, tracking_estimator), "output")
    assert output.level == WARN and output.message == "odometry at 200 Hz, expected 420"
    assert output.values["callback to published p50 (ms)"] == "0.400"
    assert output.values["IMU stamp to published p99 (ms)"] == "1.000"
    assert output.values["largest gap (ms)"] == "5.00"


def test_outputs_forecast_beyond_the_lag_are_counted_and_how_far_reported(tracking_estimator):
    """Published on time, but forecast over IMU held for a TDOA stream 0.4 s late: dead reckoning."""
    monitor = HealthMonitor(LIMITS, 0.0)
    feed_inputs(monitor, 0.0, 1.0)
    for k in range(100):
        monitor.output_published(k / 100.0, 0.0004, 0.001, 0.4 if k % 4 == 0 else 0.005)
    values = report(monitor.reports(1.0, tracking_estimator), "output").values
    assert values["forecasts beyond max_output_lag_s"] == "25"
    assert values["forecast ahead of the fused TDOA p50 (ms)"] == "5.000"
    assert values["forecast ahead of the fused TDOA max (ms)"] == "400.000"


def test_stamps_from_another_clock_are_not_taken_for_latency(tracking_estimator):
    monitor = HealthMonitor(LIMITS, 0.0)
    monitor.output_published(0.0, 0.0004, 1.7e9, 0.0)  # a bag's stamps against the wall clock
    output = report(monitor.reports(1.0, tracking_estimator), "output")
    assert output.values["IMU stamp to published"].startswith("stamps are not wall-clock time")


def test_reports_carry_the_node_name(tracking_estimator):
    reports = HealthMonitor(LIMITS, 0.0, name="/agent1/eskf_node").reports(1.0, tracking_estimator)
    assert [r.name for r in reports] == [f"/agent1/eskf_node: {part}" for part in ("imu", "tdoa", "estimator",
                                                                                     "output")]


def test_an_imu_time_jump_is_a_warning(tracking_estimator):
    monitor = HealthMonitor(LIMITS, 0.0)
    feed_inputs(monitor, 0.0, 1.0)
    tracking_estimator.process_imu(ImuSample(tracking_estimator.time_s - 30.0, (0.0, 0.0, 9.8), (0.0, 0.0, 0.0)))
    imu = report(monitor.reports(1.0, tracking_estimator), "imu")
    assert imu.level == WARN and imu.message.startswith("1 IMU time jump(s)")


def publish_outputs(monitor, start_s, duration_s, stamp_age_s, rate_hz=420.0):
    """Outputs due at `rate_hz` over [start_s, start_s + duration_s), each `stamp_age_s` old;
    the number published."""
    published = 0
    for k in range(int(duration_s * rate_hz)):
        now_s = start_s + k / rate_hz
        if monitor.publish_now(now_s, stamp_age_s):
            monitor.output_published(now_s, 0.0002, stamp_age_s, 0.0)
            published += 1
    return published


def test_outputs_behind_real_time_are_thinned_to_the_behind_rate_and_said(tracking_estimator):
    monitor = HealthMonitor(LIMITS, 0.0)
    feed_inputs(monitor, 0.0, 1.0)
    assert publish_outputs(monitor, 0.0, 1.0, stamp_age_s=0.6) == 10
    output = report(monitor.reports(1.0, tracking_estimator), "output")
    assert output.level == WARN
    assert output.message == "0.60 s behind real time: outputs thinned (410 not published)"
    assert output.values["thinned"] == "410"


def test_the_behind_warning_ends_with_the_first_period_caught_up(tracking_estimator):
    monitor = HealthMonitor(LIMITS, 0.0)
    feed_inputs(monitor, 0.0, 1.0)
    publish_outputs(monitor, 0.0, 1.0, stamp_age_s=0.6)
    monitor.reports(1.0, tracking_estimator)
    feed_inputs(monitor, 1.0, 1.0)
    assert publish_outputs(monitor, 1.0, 1.0, stamp_age_s=0.0005) == 420
    assert report(monitor.reports(2.0, tracking_estimator), "output").level == OK


def test_stamps_of_another_clock_are_never_thinned(tracking_estimator):
    """A bag's or sim time: years from the wall clock, not a lag."""
    monitor = HealthMonitor(LIMITS, 0.0)
    assert publish_outputs(monitor, 0.0, 1.0, stamp_age_s=3e7) == 420
