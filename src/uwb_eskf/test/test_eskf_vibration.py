"""A vibrating airframe: its accelerometer offset grows with the motors and moves in flight."""

import dataclasses

import numpy as np
import pytest

from uwb_eskf.core.estimator import UwbImuEstimator
from uwb_eskf.core.simulator import FlightPlan

PLAN = FlightPlan(duration_s=25.0, hold_s=2.0)


@pytest.fixture
def vibrating_config(config):
    """2.8 m/s² of vibration per sample at 200 Hz (the 2021-04-25 Crazyflie's), the shipped
    walk per vibration and bias prior."""
    return dataclasses.replace(config, accel_noise_density=0.2, anchor_bias_std_m=0.0,
                               accel_bias_walk_per_vibration=0.1, initial_accel_bias_std_m_s2=0.5)


def with_rectified_offset(flight):
    """−3 m/s² (x) and −1.5 m/s² (y) reached within 1 s of take-off, the x part swinging by
    ±30% over 8 s: what the 2021-04-25 flights show against their truth."""
    t = flight.imu[:, 0]
    ramp = np.clip(t - PLAN.hold_s, 0.0, 1.0)
    flight.imu[:, 1] -= 3.0 * ramp * (1.0 + 0.3 * np.sin(2 * np.pi * t / 8.0))
    flight.imu[:, 2] -= 1.5 * ramp
    return flight


def flown(config, anchors, flight, feed):
    estimator = UwbImuEstimator(config, anchors)
    positions = feed(estimator, flight)
    after_take_off = flight.imu[:, 0] > PLAN.hold_s + 3.0
    error = np.linalg.norm(positions[after_take_off] - flight.truth_position_m[after_take_off], axis=1)
    return estimator, float(np.sqrt(np.mean(error ** 2)))


def test_an_offset_that_moves_with_the_vibration_is_followed_without_a_re_initialisation(
        vibrating_config, anchors, simulate_with, feed):
    flight = with_rectified_offset(simulate_with(vibrating_config, 2, plan=PLAN))
    estimator, rmse_m = flown(vibrating_config, anchors, flight, feed)
    assert estimator.recoveries == [] and rmse_m < 0.1


def test_the_bias_walks_faster_the_more_the_airframe_vibrates(vibrating_config, anchors, simulate_with, feed):
    quiet = dataclasses.replace(vibrating_config, accel_noise_density=0.02)
    walks = []
    for config in (quiet, vibrating_config):
        estimator = UwbImuEstimator(config, anchors)
        feed(estimator, simulate_with(config, 3, plan=PLAN))
        walks.append(estimator.filter.accel_bias_walk_m_s3)
    quiet_walk, vibrating_walk = (np.array(walk) for walk in walks)
    assert np.all(vibrating_walk > 5.0 * quiet_walk)
