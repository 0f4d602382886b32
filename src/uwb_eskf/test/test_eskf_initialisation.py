"""Self-initialisation: levelled by gravity, positioned only by a fix that explains the data."""

import dataclasses
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from uwb_common.simulation.flight import FlightPlan, TdoaSpec
from uwb_eskf.core.estimator import Phase, UwbImuEstimator
from uwb_eskf.core.measurements import ImuSample

GROUND_CORRUPTED = TdoaSpec(ground_error_std_m=2.0)


def test_no_tracking_before_the_imu_has_been_still(config, anchors):
    estimator = UwbImuEstimator(config, anchors)
    for k in range(200):
        estimator.process_imu(ImuSample(k * 0.005, (3.0 * math.sin(k), 0.0, 9.0), (0.5, 0.0, 0.0)))
    assert estimator.phase is Phase.LEVELLING


def test_roll_and_pitch_come_from_gravity_and_yaw_from_the_parameter(config, anchors, simulate, feed):
    config = dataclasses.replace(config, initial_yaw_rad=0.4)
    plan = FlightPlan(duration_s=4.0, hold_s=3.0, initial_yaw_rad=0.4)
    flight = simulate(1, plan=plan)
    # Tilt the resting vehicle: rotate the specific force as a 0.1 rad roll would.
    roll = 0.1
    still = flight.imu[:, 0] < 2.9
    y, z = flight.imu[still, 2].copy(), flight.imu[still, 3].copy()
    flight.imu[still, 2] = math.cos(roll) * y + math.sin(roll) * z
    flight.imu[still, 3] = -math.sin(roll) * y + math.cos(roll) * z
    estimator = UwbImuEstimator(config, anchors)
    feed(estimator, dataclasses.replace(flight, imu=flight.imu[still], tdoa=flight.tdoa[flight.tdoa[:, 0] < 2.9]))
    assert estimator.phase is Phase.TRACKING
    yaw_rad, pitch_rad, roll_rad = Rotation.from_quat(estimator.filter.quaternion, scalar_first=True).as_euler("ZYX")
    assert (roll_rad, pitch_rad) == pytest.approx((roll, 0.0), abs=0.01)
    assert yaw_rad == pytest.approx(0.4, abs=0.01)


def test_corrupted_ground_data_does_not_initialise_the_position(config, anchors, simulate, feed):
    flight = simulate(2, plan=FlightPlan(duration_s=3.0, hold_s=5.0), tdoa=GROUND_CORRUPTED)
    estimator = UwbImuEstimator(config, anchors)
    feed(estimator, flight)
    assert estimator.phase is Phase.POSITIONING
    assert estimator.initialised_at_s is None


def test_initialises_near_the_truth_once_airborne(config, anchors, simulate, feed):
    flight = simulate(3, plan=FlightPlan(duration_s=8.0, hold_s=2.0), tdoa=GROUND_CORRUPTED)
    estimator = UwbImuEstimator(config, anchors)
    positions = feed(estimator, flight)
    assert estimator.initialised_at_s is not None and estimator.initialised_at_s > 2.0
    tracked = ~np.isnan(positions[:, 0])
    error = np.linalg.norm(positions[tracked] - flight.truth_position_m[tracked], axis=1)
    assert error[:20].max() < 0.5
    assert np.sqrt(np.mean(error ** 2)) < 0.2
