"""Timing edge cases and bad input: counted and skipped, never a crash, nothing good lost."""

import dataclasses
import math

import numpy as np
import pytest

from uwb_common.simulation.flight import FlightPlan
from uwb_eskf.core.estimator import Phase, UwbImuEstimator
from uwb_eskf.core.measurements import ImuSample, TdoaMeasurement

PLAN = FlightPlan(duration_s=6.0, hold_s=1.0)


@pytest.fixture
def tracking(config, anchors, simulate, feed, split):
    """An estimator tracking a simulated flight up to 5 s, and that flight."""
    flight = simulate(11, plan=PLAN)
    estimator = UwbImuEstimator(config, anchors)
    feed(estimator, split(flight, 5.0)[0])
    assert estimator.phase is Phase.TRACKING
    return estimator, flight


def last_imu(flight):
    return flight.imu[flight.imu[:, 0] < 5.0][-1]


def test_duplicate_imu_stamp_is_counted_and_skipped(tracking):
    estimator, flight = tracking
    row = last_imu(flight)
    position = list(estimator.filter.position_m)
    assert not estimator.process_imu(ImuSample(row[0], tuple(row[1:4]), tuple(row[4:7])))
    assert estimator.counters.imu_duplicate_stamp == 1
    assert estimator.filter.position_m == position


def test_backwards_imu_stamp_is_counted_and_skipped(tracking):
    estimator, flight = tracking
    row = last_imu(flight)
    assert not estimator.process_imu(ImuSample(row[0] - 0.2, tuple(row[1:4]), tuple(row[4:7])))
    assert estimator.counters.imu_backwards_stamp == 1


def test_sample_after_a_backwards_stamp_propagates_from_the_newest_stamp(tracking):
    estimator, flight = tracking
    row = last_imu(flight)
    estimator.process_imu(ImuSample(row[0] - 0.2, tuple(row[1:4]), tuple(row[4:7])))
    # 5 ms after the newest stamp, 205 ms after the backwards one (which would be a gap).
    assert estimator.process_imu(ImuSample(row[0] + 0.005, tuple(row[1:4]), tuple(row[4:7])))
    assert estimator.counters.imu_gaps == 0


def test_imu_gap_is_counted_and_propagated_across(tracking):
    estimator, flight = tracking
    row = last_imu(flight)
    variance_before = estimator.filter.covariance[0, 0]
    assert estimator.process_imu(ImuSample(row[0] + 0.1, tuple(row[1:4]), tuple(row[4:7])))
    assert estimator.counters.imu_gaps == 1
    assert estimator.filter.covariance[0, 0] > variance_before
    assert estimator.phase is Phase.TRACKING


def test_imu_time_jump_restarts_positioning_and_is_recorded(tracking):
    estimator, flight = tracking
    row = last_imu(flight)
    estimator.process_imu(ImuSample(row[0] + 10.0, tuple(row[1:4]), tuple(row[4:7])))
    assert estimator.counters.imu_time_jumps == 1
    assert estimator.phase is Phase.POSITIONING
    assert "time jump" in estimator.recoveries[-1].cause


def test_backwards_time_jump_restarts_on_the_new_time_base(tracking):
    """A looped bag or a reset clock: later samples are used, not skipped as backwards."""
    estimator, flight = tracking
    row = last_imu(flight)
    estimator.process_imu(ImuSample(row[0] - 4.0, tuple(row[1:4]), tuple(row[4:7])))
    assert estimator.counters.imu_time_jumps == 1
    assert estimator.phase is Phase.POSITIONING
    assert estimator.process_imu(ImuSample(row[0] - 3.995, tuple(row[1:4]), tuple(row[4:7])))
    assert estimator.counters.imu_backwards_stamp == 0


@pytest.fixture
def tracking_resetting_on_jumps_back(config, anchors, simulate, feed, split):
    """As `tracking`, with reset_on_time_jump_back (config/eskf.yaml's choice)."""
    flight = simulate(11, plan=PLAN)
    estimator = UwbImuEstimator(dataclasses.replace(config, reset_on_time_jump_back=True), anchors)
    feed(estimator, split(flight, 5.0)[0])
    assert estimator.phase is Phase.TRACKING
    return estimator, flight


def test_a_time_jump_forward_keeps_the_attitude_where_a_reset_would_wait_for_stillness(
        tracking_resetting_on_jumps_back):
    """An outage (samples lost): levelling again would need the IMU still, which a moving vehicle never is."""
    estimator, flight = tracking_resetting_on_jumps_back
    row = last_imu(flight)
    quaternion = tuple(estimator.filter.quaternion)
    estimator.process_imu(ImuSample(row[0] + 0.6, tuple(row[1:4]), tuple(row[4:7])))
    assert estimator.counters.imu_time_jumps == 1
    assert estimator.phase is Phase.POSITIONING
    assert tuple(estimator.filter.quaternion) == quaternion


def test_a_time_jump_back_resets_the_whole_estimator_when_configured(tracking_resetting_on_jumps_back):
    estimator, flight = tracking_resetting_on_jumps_back
    row = last_imu(flight)
    estimator.process_imu(ImuSample(row[0] - 4.0, tuple(row[1:4]), tuple(row[4:7])))
    assert estimator.phase is Phase.LEVELLING
    assert "estimator reset" in estimator.recoveries[-1].action


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_imu_sample_is_counted_and_skipped(tracking, bad):
    estimator, flight = tracking
    row = last_imu(flight)
    assert not estimator.process_imu(ImuSample(row[0] + 0.005, (bad, 0.0, 9.8), (0.0, 0.0, 0.0)))
    assert estimator.counters.imu_non_finite == 1
    assert all(math.isfinite(value) for value in estimator.filter.position_m)


@pytest.mark.parametrize(("distance", "variance"), [(math.nan, 0.0), (math.inf, 0.0), (0.5, math.nan)])
def test_non_finite_tdoa_is_counted_and_skipped(tracking, distance, variance):
    estimator, flight = tracking
    row = last_imu(flight)
    assert not estimator.process_tdoa(TdoaMeasurement(row[0], 0, 1, distance, variance))
    assert estimator.counters.tdoa_non_finite == 1


def test_tdoa_with_unknown_anchors_is_counted_per_anchor(tracking):
    estimator, flight = tracking
    row = last_imu(flight)
    assert not estimator.process_tdoa(TdoaMeasurement(row[0], 0, 42, 0.5))
    assert not estimator.process_tdoa(TdoaMeasurement(row[0], 42, 43, 0.5))
    assert dict(estimator.counters.tdoa_unknown_anchor) == {42: 2, 43: 1}


def test_tdoa_between_the_same_anchor_is_counted_and_skipped(tracking):
    estimator, flight = tracking
    assert not estimator.process_tdoa(TdoaMeasurement(last_imu(flight)[0], 3, 3, 0.0))
    assert estimator.counters.tdoa_same_anchor == 1


def test_repeated_tdoa_message_is_counted_and_fused_once(tracking):
    estimator, flight = tracking
    late = flight.tdoa[flight.tdoa[:, 0] >= 5.0][0]
    accepted_before = estimator.counters.tdoa_accepted
    assert estimator.process_tdoa(TdoaMeasurement(late[0], int(late[1]), int(late[2]), late[3]))
    assert not estimator.process_tdoa(TdoaMeasurement(late[0], int(late[1]), int(late[2]), late[3]))
    assert estimator.counters.tdoa_duplicate == 1
    assert estimator.counters.tdoa_accepted == accepted_before + 1


def test_tdoa_stamped_slightly_before_the_last_imu_sample_is_used(tracking):
    estimator, flight = tracking
    row = last_imu(flight)
    accepted_before = estimator.counters.tdoa_accepted
    late = flight.tdoa[flight.tdoa[:, 0] >= 5.0][0]
    assert estimator.process_tdoa(TdoaMeasurement(row[0] - 0.003, int(late[1]), int(late[2]), late[3]))
    assert estimator.counters.tdoa_accepted == accepted_before + 1


def test_tdoa_far_older_than_the_imu_is_counted_as_stale(tracking):
    estimator, flight = tracking
    row = last_imu(flight)
    assert not estimator.process_tdoa(TdoaMeasurement(row[0] - 1.0, 0, 1, 0.5))
    assert estimator.counters.tdoa_stale == 1


def test_tracking_continues_after_bad_input(tracking, feed, split):
    estimator, flight = tracking
    row = last_imu(flight)
    estimator.process_imu(ImuSample(row[0] + 0.001, (math.nan,) * 3, (0.0,) * 3))
    estimator.process_tdoa(TdoaMeasurement(row[0], 0, 99, 1.0))
    positions = feed(estimator, split(flight, 5.0)[1])
    assert np.linalg.norm(positions[-1] - flight.truth_position_m[-1]) < 0.3
