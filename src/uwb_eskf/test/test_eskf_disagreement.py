"""Which is wrong when a fix disagrees with the state: the position or the IMU (judge_drift)."""

import numpy as np
import pytest

from uwb_common.simulation.flight import FlightPlan
from uwb_eskf.core.disagreement import Culprit, Sighting, judge_drift
from uwb_eskf.core.estimator import UwbImuEstimator

FIX_COVARIANCE = np.eye(3) * 0.1 ** 2


def sighting(time_s, disagreement_m):
    return Sighting(time_s, np.asarray(disagreement_m, float) + 1.0, FIX_COVARIANCE, np.ones(3))


def test_a_disagreement_that_holds_between_two_fixes_blames_the_position():
    verdict = judge_drift(sighting(0.0, [0.8, -0.5, 0.1]), sighting(0.9, [0.9, -0.45, 0.1]))
    assert verdict.culprit is Culprit.POSITION
    assert "position is off" in verdict.evidence


def test_a_disagreement_that_grows_between_two_fixes_blames_the_imu():
    verdict = judge_drift(sighting(0.0, [0.15, 0.0, 0.0]), sighting(0.9, [1.0, 0.1, 0.0]))
    assert verdict.culprit is Culprit.IMU
    assert "grew from 0.15 to 1.00 m in 0.9 s" in verdict.evidence


def test_without_an_earlier_fix_the_position_is_blamed():
    assert judge_drift(None, sighting(0.9, [1.0, 0.0, 0.0])).culprit is Culprit.POSITION


PLAN = FlightPlan(duration_s=14.0, hold_s=2.0)
BIAS_STEP_M_S2 = 3.0
BIAS_STEP_AT_S = PLAN.hold_s + 0.5


@pytest.fixture
def biased_in_flight(simulate):
    """Half a second after take-off the accelerometer's x offset ramps to 3 m/s² within
    0.5 s, more than its prior (0.2 m/s² std) and its random walk can take up."""
    flight = simulate(1, plan=PLAN)
    ramp = np.clip((flight.imu[:, 0] - BIAS_STEP_AT_S) / 0.5, 0.0, 1.0)
    flight.imu[:, 1] += BIAS_STEP_M_S2 * ramp
    return flight


def test_a_3_m_s2_bias_appearing_in_flight_is_blamed_on_the_imu_and_learnt(config, anchors, biased_in_flight, feed):
    """Measured on ten such flights: one or two re-initialisations, the bias within 0.3 m/s²
    1.2-2.4 s after the ramp; re-initialising the position alone (before 2026-12-24) took
    four to six in 14 s and had not learnt it by the end."""
    estimator = UwbImuEstimator(config, anchors)
    positions = feed(estimator, biased_in_flight)
    (event,) = estimator.recoveries
    assert "the IMU's drift" in event.action and "accelerometer bias std widened" in event.action
    assert BIAS_STEP_AT_S < event.time_s < BIAS_STEP_AT_S + 2.0
    assert estimator.filter.accel_bias_m_s2[0] == pytest.approx(BIAS_STEP_M_S2, abs=0.2)
    settled = biased_in_flight.imu[:, 0] > event.time_s + 2.0
    error_m = np.linalg.norm(positions[settled] - biased_in_flight.truth_position_m[settled], axis=1)
    assert np.sqrt(np.mean(error_m ** 2)) < 0.1


def test_a_pose_set_off_is_blamed_on_the_position_and_the_biases_are_kept(config, anchors, simulate, feed, split):
    flight = simulate(2, plan=PLAN)
    before, after = split(flight, 6.0)
    estimator = UwbImuEstimator(config, anchors)
    feed(estimator, before)
    accel_bias_variance = np.diag(estimator.filter.covariance)[9:12].copy()
    wrong_m = flight.truth_position_m[len(before.imu) - 1] + (1.0, -0.8, 0.3)
    estimator.set_pose(wrong_m, flight.truth_quaternion[len(before.imu) - 1], np.eye(6) * 1e-4)
    positions = feed(estimator, after)
    event = estimator.recoveries[1]  # the first records the set pose
    assert "the position is off" in event.action and "re-initialised" in event.action
    assert np.all(np.diag(estimator.filter.covariance)[9:12] <= 2 * accel_bias_variance)
    assert np.linalg.norm(positions[-1] - flight.truth_position_m[-1]) < 0.2
