"""Per-anchor range bias states on simulated flights whose anchors carry Gauss–Markov biases."""

import dataclasses

import numpy as np
import pytest

from uwb_common.simulation.flight import FlightPlan, TdoaSpec
from uwb_eskf.core.config import EskfConfig
from uwb_eskf.core.estimator import UwbImuEstimator
from uwb_eskf.core.measurements import in_arrival_order
from uwb_eskf.core.metrics import CHI2_3DOF_95
from uwb_eskf.core.runner import MeasurementRunner

PLAN = FlightPlan(duration_s=30.0, hold_s=1.0)
BIASED = TdoaSpec(std_m=0.08, anchor_bias_std_m=0.2, anchor_bias_time_constant_s=5.0)
SCORED_FROM_S = 5.0


@pytest.fixture(scope="module")
def biased_flight(simulate_with):
    return simulate_with(EskfConfig(), 71, plan=PLAN, tdoa=BIASED)


@pytest.fixture
def modelled(config):
    """The simulated biases modelled as they are."""
    return dataclasses.replace(config, tdoa_std_m=BIASED.std_m, anchor_bias_std_m=BIASED.anchor_bias_std_m,
                               anchor_bias_time_constant_s=BIASED.anchor_bias_time_constant_s,
                               tdoa_rejection_threshold=6.0)


def tracked(estimator, flight):
    """(position error, position covariance, anchor biases) of every output after SCORED_FROM_S."""
    runner = MeasurementRunner(estimator, 1e9)
    for measurement in in_arrival_order(flight.imu, flight.tdoa):
        for output in runner.add(measurement).outputs:  # the filter's biases are those of this output
            k = np.searchsorted(flight.imu[:, 0], output.time_s)
            if flight.truth_time_s[k] >= SCORED_FROM_S:
                yield (np.subtract(output.position_m, flight.truth_position_m[k]), output.covariance[:3, :3],
                       np.array(estimator.filter.anchor_bias_m), flight.truth_anchor_bias_m[k])


def share_inside_95(estimator, flight) -> float:
    inside = [error @ np.linalg.solve(covariance, error) <= CHI2_3DOF_95
              for error, covariance, *_ in tracked(estimator, flight)]
    assert len(inside) > 1000
    return float(np.mean(inside))


def test_with_bias_states_95_percent_of_position_errors_fall_inside_the_95_percent_bound(
        modelled, anchors, biased_flight):
    assert share_inside_95(UwbImuEstimator(modelled, anchors), biased_flight) > 0.9


def test_white_noise_of_the_same_size_instead_makes_the_filter_overconfident(modelled, anchors, biased_flight):
    white = dataclasses.replace(modelled, anchor_bias_std_m=0.0,
                                tdoa_std_m=float(np.hypot(BIASED.std_m, BIASED.anchor_bias_std_m * np.sqrt(2))))
    assert share_inside_95(UwbImuEstimator(white, anchors), biased_flight) < 0.5


def test_the_estimated_biases_follow_the_true_ones(modelled, anchors, biased_flight):
    samples = list(tracked(UwbImuEstimator(modelled, anchors), biased_flight))[::50]
    # Their sum is unobservable from differences: compared with the mean removed.
    estimated = np.concatenate([biases - biases.mean() for *_, biases, _ in samples])
    truth = np.concatenate([true - true.mean() for *_, true in samples])
    assert np.corrcoef(estimated, truth)[0, 1] > 0.75
