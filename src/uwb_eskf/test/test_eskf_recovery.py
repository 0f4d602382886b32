"""Lock-out detection and recovery: re-initialise from a fix, else widen, always recorded."""

import dataclasses

import numpy as np

from uwb_common.simulation.flight import FlightPlan
from uwb_eskf.core.estimator import Phase, UwbImuEstimator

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


def test_a_stretch_unfused_for_max_unfused_s_without_a_passing_fix_widens_the_covariance(
        config, anchors, simulate, feed):
    flight = simulate(6, plan=PLAN)
    tdoa = flight.tdoa.copy()
    jammed = (tdoa[:, 0] >= LOCK_OUT_AT_S) & (tdoa[:, 0] < LOCK_OUT_AT_S + 1.0)
    tdoa[jammed, 3] += 20.0  # far beyond any gate, and no position explains them
    estimator = UwbImuEstimator(config, anchors)
    positions = feed(estimator, dataclasses.replace(flight, tdoa=tdoa))
    (event,) = [event for event in estimator.recoveries if "widened" in event.action]
    assert event.cause == f"no TDOA fused for {config.max_unfused_s:g} s"
    assert LOCK_OUT_AT_S + config.max_unfused_s <= event.time_s < LOCK_OUT_AT_S + config.max_unfused_s + 0.05
    assert np.linalg.norm(positions[-1] - flight.truth_position_m[-1]) < 0.3


def corrupt(flight, start_s: float, duration_s: float, seed: int):
    """The flight with its TDOA off by metres (as on the ground) for `duration_s` from `start_s`."""
    tdoa = flight.tdoa.copy()
    bad = (tdoa[:, 0] >= start_s) & (tdoa[:, 0] < start_s + duration_s)
    tdoa[bad, 3] += np.random.default_rng(seed).normal(0.0, 2.0, bad.sum())
    return dataclasses.replace(flight, tdoa=tdoa)


def test_tdoa_no_position_explains_are_outweighed_not_a_reason_to_stop_listening(config, anchors, simulate, feed):
    robust = dataclasses.replace(config, tdoa_full_weight_threshold=2.5, tdoa_rejection_threshold=8.0)
    flight = simulate(8, plan=PLAN)
    estimator = UwbImuEstimator(robust, anchors)
    positions = feed(estimator, corrupt(flight, LOCK_OUT_AT_S, 1.5, seed=8))
    longest = estimator.longest_unfused
    assert longest is None or longest.duration_s <= robust.max_unfused_s
    assert estimator.counters.tdoa_accepted > estimator.counters.tdoa_full_weight  # the corrupted ones, outweighed
    assert np.linalg.norm(positions[-1] - flight.truth_position_m[-1]) < 0.3


def test_a_suspect_block_that_a_fix_agrees_with_changes_nothing(config, anchors, simulate, feed):
    every_block_suspect = dataclasses.replace(config, lockout_median_nis=1e-6)
    estimator = UwbImuEstimator(every_block_suspect, anchors)
    feed(estimator, simulate(9, plan=PLAN))
    assert estimator.counters.tdoa_accepted > 20 * every_block_suspect.lockout_window  # many blocks judged
    assert estimator.recoveries == []
def test_clean_flight_needs_no_recovery(config, anchors, simulate, feed):
    estimator = UwbImuEstimator(config, anchors)
    feed(estimator, simulate(7, plan=PLAN))
    assert estimator.recoveries == []
    assert estimator.counters.tdoa_rejected < 0.02 * estimator.counters.tdoa_accepted

