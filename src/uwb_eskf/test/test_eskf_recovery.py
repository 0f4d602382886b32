"""Lock-out detection and recovery: re-initialise from a fix, else widen, always recorded."""

import dataclasses

import numpy as np

from uwb_eskf.core.config import MAX_ORDERED_PAIRS
from uwb_eskf.core.estimator import Phase, UwbImuEstimator
from uwb_eskf.core.simulator import FlightPlan

PLAN = FlightPlan(duration_s=12.0, hold_s=1.0)
LOCK_OUT_AT_S = 6.0


def lock_out(estimator, offset_m):
    """Move the estimate by `offset_m` and make it confident: every TDOA now fails the gate."""
    assert estimator.phase is Phase.TRACKING
    for axis in range(3):
        estimator.filter.position_m[axis] += offset_m[axis]
    estimator.filter.covariance[:6, :6] *= 1e-4


def test_lock_out_is_detected_and_the_position_re_initialised(config, anchors, simulate, feed, split):
    flight = simulate(5, plan=PLAN)
    before, after = split(flight, LOCK_OUT_AT_S)
    estimator = UwbImuEstimator(config, anchors)
    feed(estimator, before)
    lock_out(estimator, (2.0, -1.5, 0.5))
    positions = feed(estimator, after)
    event = estimator.recoveries[0]
    assert ("rejected" in event.cause or "NIS" in event.cause) and "re-initialised" in event.action
    assert LOCK_OUT_AT_S <= event.time_s < LOCK_OUT_AT_S + 1.0
    assert np.linalg.norm(positions[-1] - flight.truth_position_m[-1]) < 0.3


def test_with_too_few_tdoa_for_a_fix_the_covariance_is_widened(config, anchors, simulate, feed, split):
    flight = simulate(6, plan=PLAN)
    before, after = split(flight, LOCK_OUT_AT_S)
    # No fix can ever pass: tracking starts from set_pose, and a lock-out has no fix to use.
    estimator = UwbImuEstimator(dataclasses.replace(config, fix_min_pairs=MAX_ORDERED_PAIRS), anchors)
    feed(estimator, before)
    now = len(before.imu) - 1
    estimator.set_pose(flight.truth_position_m[now], flight.truth_quaternion[now], np.zeros((6, 6)))
    lock_out(estimator, (1.5, 1.5, 1.5))
    positions = feed(estimator, after)
    assert "widened" in estimator.recoveries[1].action
    assert np.linalg.norm(positions[-1] - flight.truth_position_m[-1]) < 0.3


def corrupt(flight, start_s: float, duration_s: float, seed: int):
    """The flight with its TDOA off by metres (as on the ground) for `duration_s` from `start_s`."""
    tdoa = flight.tdoa.copy()
    bad = (tdoa[:, 0] >= start_s) & (tdoa[:, 0] < start_s + duration_s)
    tdoa[bad, 3] += np.random.default_rng(seed).normal(0.0, 2.0, bad.sum())
    return dataclasses.replace(flight, tdoa=tdoa)


def test_when_no_position_explains_the_tdoa_fusion_is_suspended(config, anchors, simulate, feed, split):
    flight = simulate(8, plan=PLAN)
    noisy = corrupt(flight, LOCK_OUT_AT_S, 1.5, seed=8)
    estimator = UwbImuEstimator(config, anchors)
    positions = feed(estimator, split(noisy, LOCK_OUT_AT_S + 1.5)[0])
    assert [("suspended" in event.action) for event in estimator.recoveries] == [True]
    assert estimator.counters.tdoa_while_suspended > 0
    assert np.linalg.norm(positions[-1] - flight.truth_position_m[len(positions) - 1]) < 0.5


def test_fusion_resumes_once_a_fix_explains_the_tdoa_again(config, anchors, simulate, feed):
    flight = simulate(9, plan=PLAN)
    estimator = UwbImuEstimator(config, anchors)
    positions = feed(estimator, corrupt(flight, LOCK_OUT_AT_S, 1.5, seed=9))
    assert "resumed" in estimator.recoveries[-1].action
    assert np.linalg.norm(positions[-1] - flight.truth_position_m[-1]) < 0.3


def test_clean_flight_needs_no_recovery(config, anchors, simulate, feed):
    estimator = UwbImuEstimator(config, anchors)
    feed(estimator, simulate(7, plan=PLAN))
    assert estimator.recoveries == []
    assert estimator.counters.tdoa_rejected < 0.02 * estimator.counters.tdoa_accepted

