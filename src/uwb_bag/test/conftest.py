"""Fixtures of the uwb_bag tests: simulated flights to write as bags (write_project_bag comes
from uwb_bag.testing, loaded by the root conftest)."""

import numpy as np
import pytest

from uwb_common.core.anchors import load_anchors
from uwb_common.core.imu import ImuNoise
from uwb_common.simulation.flight import FlightPlan, TdoaSpec, simulate_flight

# A Crazyflie-like IMU and LPS deck: the bags only need plausible rows.
IMU_NOISE = ImuNoise(accel_noise_density=0.02, gyro_noise_density=0.002, accel_bias_random_walk=0.005,
                     gyro_bias_random_walk=0.0002)
LEVER_ARM_M = (-0.01245, 0.00127, 0.0908)


@pytest.fixture(scope="session")
def anchor_positions(config_dir):
    anchors = load_anchors(config_dir / "anchors" / "util_0426.yaml")
    return {anchor_id: anchors.position_m(anchor_id) for anchor_id in anchors.ids}


@pytest.fixture(scope="session")
def simulate(anchor_positions):
    """simulate(seed, plan=..., tdoa=...) → SimulatedFlight around the UTIL constellation."""

    def run(seed: int = 0, plan: FlightPlan | None = None, tdoa: TdoaSpec | None = None):
        return simulate_flight(anchor_positions, plan or FlightPlan(), tdoa or TdoaSpec(), IMU_NOISE, LEVER_ARM_M,
                               np.random.default_rng(seed))

    return run
