"""A vibrating airframe: its accelerometer offset follows the vibration (rectification)."""

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from uwb_common.simulation.flight import FlightPlan, TdoaSpec, simulate_flight
from uwb_eskf.core.config import EskfConfig
from uwb_eskf.core.estimator import UwbImuEstimator
from uwb_eskf.core.measurements import in_arrival_order
from uwb_eskf.core.runner import MeasurementRunner

PLAN = FlightPlan(duration_s=25.0, hold_s=2.0)
RECTIFICATION = (-1.0, -0.8, 0.0)  # offset per m/s² of vibration std, per body axis: the 2021-04-25 Crazyflie's


@pytest.fixture
def vibrating_config(config):
    """A filter whose accelerometer noise covers 1–4 m/s² of vibration per sample at 200 Hz,
    with the shipped rectification prior."""
    return dataclasses.replace(config, accel_noise_density=0.2, anchor_bias_std_m=0.0, accel_rectification_std=0.5,
                               initial_accel_bias_std_m_s2=0.2)


@pytest.fixture(scope="module")
def rectified_flight(anchor_positions):
    """A quiet IMU, then from take-off 1–4 m/s² of vibration per sample swinging over 5 s, and
    an offset of RECTIFICATION times it: −4 m/s² in x at the peaks, as the 2021-04-25 flights
    show against their truth (their z offset does not move)."""
    quiet = dataclasses.replace(EskfConfig(), accel_noise_density=0.02)
    rng = np.random.default_rng(2)
    flight = simulate_flight(anchor_positions, PLAN, TdoaSpec(), quiet.imu_noise(), quiet.lever_arm_m, rng)
    t = flight.imu[:, 0]
    in_flight = np.clip(t - PLAN.hold_s, 0.0, 1.0)
    vibration = in_flight * (1.0 + 1.5 * (1.0 + np.sin(2 * np.pi * t / 5.0)))
    flight.imu[:, 1:4] += rng.normal(size=(len(t), 3)) * vibration[:, None]
    flight.imu[:, 1:4] += np.outer(vibration, RECTIFICATION)
    return flight


def fly(config, anchors, flight):
    """The estimator after the flight, and each IMU sample's position error (m) and tilt error
    (rad, the angle between the true and estimated body z axes) from 3 s after take-off."""
    estimator = UwbImuEstimator(config, anchors)
    runner = MeasurementRunner(estimator, output_rate_hz=1e9)
    times, positions, quaternions = [], [], []
    for output in (output for step in runner.run(in_arrival_order(flight.imu, flight.tdoa)) for output in step.outputs):
        times.append(output.time_s)
        positions.append(output.position_m)
        quaternions.append(output.quaternion)
    index = np.searchsorted(flight.truth_time_s, times)
    scored = np.asarray(times) > PLAN.hold_s + 3.0
    position_error = np.linalg.norm(np.asarray(positions) - flight.truth_position_m[index], axis=1)[scored]
    up = np.array([0.0, 0.0, 1.0])
    estimated_up = Rotation.from_quat(np.asarray(quaternions), scalar_first=True).apply(up)
    true_up = Rotation.from_quat(flight.truth_quaternion[index], scalar_first=True).apply(up)
    tilt_error = np.arccos(np.clip(np.sum(estimated_up * true_up, axis=1), -1.0, 1.0))[scored]
    return estimator, position_error, tilt_error


def test_the_rectification_of_each_axis_is_learnt_in_flight(vibrating_config, anchors, rectified_flight):
    estimator, position_error, _ = fly(vibrating_config, anchors, rectified_flight)
    assert estimator.recoveries == []
    assert np.allclose(estimator.filter.rectification, RECTIFICATION, atol=0.15)
    assert np.sqrt(np.mean(position_error ** 2)) < 0.1


def test_an_offset_that_follows_the_vibration_is_not_taken_for_a_tilt(vibrating_config, anchors, rectified_flight):
    """Without the rectification states the same filter explains the moving offset by tilting
    (measured: 1.3° median tilt error with them, 13.6° and a re-initialisation without)."""
    _, _, tilt_error = fly(vibrating_config, anchors, rectified_flight)
    _, _, tilt_error_without = fly(dataclasses.replace(vibrating_config, accel_rectification_std=0.0), anchors,
                                   rectified_flight)
    assert np.degrees(np.percentile(tilt_error, 95)) < 4.0
    assert np.degrees(np.percentile(tilt_error_without, 95)) > 8.0
