"""Gating on simulated hostile data: gross outliers and NLOS biases are rejected, tracking holds."""

import numpy as np

from uwb_common.simulation.flight import FlightPlan, TdoaSpec
from uwb_eskf.core.estimator import UwbImuEstimator

PLAN = FlightPlan(duration_s=12.0, hold_s=1.0)


def test_gross_outliers_and_nlos_bias_do_not_derail_tracking(config, anchors, simulate, feed):
    hostile = TdoaSpec(outlier_probability=0.03, nlos_probability=0.05)
    flight = simulate(10, plan=PLAN, tdoa=hostile)
    estimator = UwbImuEstimator(config, anchors)
    positions = feed(estimator, flight)
    tracked = ~np.isnan(positions[:, 0])
    error = np.linalg.norm(positions[tracked] - flight.truth_position_m[tracked], axis=1)
    assert error.max() < 0.5 and np.sqrt(np.mean(error ** 2)) < 0.15
    assert estimator.counters.tdoa_rejected >= 0.02 * estimator.counters.tdoa
