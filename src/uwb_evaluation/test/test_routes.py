"""Pedestrian routes: the walk they describe, and an IMU that integrates back to it."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from uwb_common.core.imu import GRAVITY_M_S2, ImuNoise
from uwb_evaluation.core.routes import Gait, PedestrianRoute, route_from_environment, route_names
from uwb_placement.core.environment import EnvironmentFileError, load_environment, parse_environment

NOISELESS = ImuNoise(0.0, 0.0, 0.0, 0.0)
SQUARE_M = [[0.0, 0.0, 1.2], [6.0, 0.0, 1.2], [6.0, 4.0, 1.2], [1.0, 4.0, 1.2]]


def strapdown(imu: np.ndarray, position_m: np.ndarray, velocity_m_s: np.ndarray, attitude: Rotation) -> np.ndarray:
    """Positions from integrating the IMU (trapezoidal rule) from the first sample's true state."""
    positions = [position_m]
    for before, after in itertools.pairwise(imu):
        dt_s = after[0] - before[0]
        next_attitude = attitude * Rotation.from_rotvec(0.5 * dt_s * (before[4:7] + after[4:7]))
        mean_force = 0.5 * (attitude.apply(before[1:4]) + next_attitude.apply(after[1:4]))
        acceleration = mean_force - np.array([0.0, 0.0, GRAVITY_M_S2])
        position_m = position_m + velocity_m_s * dt_s + 0.5 * acceleration * dt_s ** 2
        velocity_m_s = velocity_m_s + acceleration * dt_s
        attitude = next_attitude
        positions.append(position_m)
    return np.array(positions)


def test_noiseless_imu_integrates_back_to_the_route():
    route = PedestrianRoute(SQUARE_M, hold_s=1.0)
    motion, imu = route.imu(1000.0, NOISELESS, np.random.default_rng(0))
    integrated = strapdown(imu.imu, motion.position_m[0], motion.velocity_m_s[0], motion.attitude[0])
    drift_m = np.linalg.norm(integrated - motion.position_m, axis=1)
    assert route.duration_s > 12.0  # 15 m at 1.2 m/s, round three corners, with gait and sway
    assert drift_m.max() < 0.02


def test_walker_stands_still_then_walks_at_pedestrian_speed_and_stops_at_the_end():
    route = PedestrianRoute(SQUARE_M, hold_s=2.0)
    motion = route.motion(np.arange(0.0, route.duration_s + 1.0, 0.01))
    speed = np.linalg.norm(motion.velocity_m_s, axis=1)
    holding = motion.time_s < 2.0
    cruising = (motion.time_s > 4.0) & (motion.time_s < 5.0)  # the first straight, after the speed-up
    assert speed[holding].max() == pytest.approx(0.0, abs=1e-6)
    assert np.median(speed[cruising]) == pytest.approx(1.2, abs=0.1)
    np.testing.assert_allclose(motion.position_m[-1], SQUARE_M[-1], atol=1e-6)
    assert speed[-1] == pytest.approx(0.0, abs=1e-6)


def test_heading_follows_the_path_and_the_gait_bounces_at_the_step_frequency():
    route = PedestrianRoute(SQUARE_M, 1.0, Gait(bounce_m=0.03, step_frequency_hz=2.0))
    time_s = np.arange(3.0, 4.5, 0.002)  # the first straight, eastwards
    euler = route.euler_rad(time_s)
    assert np.abs(euler[:, 2]).max() < 0.01
    height = route.position_m(time_s)[:, 2] - 1.2
    spectrum = np.abs(np.fft.rfft(height - height.mean()))
    frequency_hz = np.fft.rfftfreq(len(height), 0.002)[np.argmax(spectrum)]
    assert frequency_hz == pytest.approx(2.0, abs=0.7)
    assert height.max() == pytest.approx(0.03, abs=0.005)
    # 8 m walked (2 m up the second leg, heading north): the speed-up cost half its ramp.
    north = route.euler_rad(np.array([route.hold_s + 8.0 / 1.2 + 0.5 * route.gait.ramp_s]))[0, 2]
    assert route.distance_m(np.array([route.hold_s + 8.0 / 1.2 + 0.5 * route.gait.ramp_s]))[0] == pytest.approx(8.0)
    assert north == pytest.approx(np.pi / 2, abs=0.05)


def test_a_hairpin_route_is_refused_with_the_reason():
    with pytest.raises(ValueError, match="turns 180° at waypoint 1"):
        PedestrianRoute([[0.0, 0.0, 1.0], [5.0, 0.0, 1.0], [0.0, 0.0, 1.0]], hold_s=1.0)


def test_every_cafeteria_route_lies_in_free_space_and_the_default_comes_first(config_dir):
    environment = load_environment(config_dir / "environments" / "cafeteria_hallway.yaml")
    names = route_names(environment)
    assert names[0] == "trajectory" and len(names) == 5
    for name in names:
        assert route_from_environment(environment, name, hold_s=1.0).length_m > 15.0


def test_a_route_whose_rounded_corner_cuts_into_an_obstacle_is_refused():
    environment = parse_environment({
        "name": "corner", "frame_id": "map",
        "rooms": [{"name": "room", "min": [0.0, 0.0, 0.0], "max": [10.0, 10.0, 3.0]}],
        "obstacles": [{"name": "pillar", "min": [4.7, 1.1, 0.0], "max": [4.9, 1.3, 3.0], "material": "metal"}],
        "mounting": [{"name": "walls", "kind": "room_walls", "room": "room", "z": [0.3, 2.8], "spacing_m": 1.0,
                      "clearance_m": 0.1}],
        "samples": {"walk": {"kind": "trajectory", "waypoints": [[1.0, 1.0, 1.2], [5.0, 1.0, 1.2], [5.0, 6.0, 1.2]],
                             "spacing_m": 1.0}},
        "default_samples": "walk",
    })
    with pytest.raises(EnvironmentFileError, match="leaves the free space"):
        route_from_environment(environment, "walk", hold_s=1.0)
