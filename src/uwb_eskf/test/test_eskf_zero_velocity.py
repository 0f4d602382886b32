"""Zero-velocity updates: at rest the velocity is pinned, in motion they never fire."""

import dataclasses

import numpy as np
import pytest

from uwb_common.simulation.flight import FlightPlan
from uwb_eskf.core.estimator import Phase, UwbImuEstimator

RESTING = FlightPlan(duration_s=6.0, hold_s=10.0)


@pytest.fixture
def quiet_config(config):
    """An IMU as quiet as a Crazyflie's with its motors off."""
    return dataclasses.replace(config, accel_noise_density=0.003, gyro_noise_density=0.0003)


def run(config, anchors, flight, feed):
    estimator = UwbImuEstimator(config, anchors)
    feed(estimator, flight)
    assert estimator.phase is Phase.TRACKING
    return estimator


def test_at_rest_the_velocity_is_pinned_to_zero(quiet_config, anchors, simulate_with, feed):
    estimator = run(quiet_config, anchors, simulate_with(quiet_config, 31, plan=RESTING), feed)
    assert estimator.counters.zero_velocity_updates > 0
    assert np.linalg.norm(estimator.filter.velocity_m_s) < 0.02
    assert np.diag(estimator.filter.covariance)[3:6].max() < 0.02 ** 2


def test_at_rest_the_gyro_reads_its_bias(quiet_config, anchors, simulate_with, feed):
    gyro_bias = np.array([0.004, -0.003, 0.002])
    flight = simulate_with(quiet_config, 32, plan=RESTING, gyro_bias_rad_s=gyro_bias)
    estimator = run(quiet_config, anchors, flight, feed)
    assert np.abs(np.array(estimator.filter.gyro_bias_rad_s) - flight.truth_gyro_bias_rad_s[-1]).max() < 3e-4


def test_zero_velocity_updates_can_be_switched_off(quiet_config, anchors, simulate_with, feed):
    config = dataclasses.replace(quiet_config, zero_velocity_updates=False)
    estimator = run(config, anchors, simulate_with(config, 31, plan=RESTING), feed)
    assert estimator.counters.zero_velocity_updates == 0
    assert np.diag(estimator.filter.covariance)[3:6].max() > 0.02 ** 2


def test_no_zero_velocity_update_while_moving(quiet_config, anchors, simulate_with, feed, split):
    plan = FlightPlan(duration_s=12.0, hold_s=3.0)
    # From half-way through the ease into the pattern the vehicle is clearly moving.
    resting, moving = split(simulate_with(quiet_config, 32, plan=plan), plan.hold_s + plan.ramp_s / 2)
    estimator = run(quiet_config, anchors, resting, feed)
    at_take_off = estimator.counters.zero_velocity_updates
    feed(estimator, moving)
    assert at_take_off > 0
    assert estimator.counters.zero_velocity_updates == at_take_off
