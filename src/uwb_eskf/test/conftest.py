"""Fixtures shared by the uwb_eskf tests: the UTIL constellation and simulated flights."""

import dataclasses

import numpy as np
import pytest

from uwb_common.core.anchors import load_anchors
from uwb_common.simulation.flight import FlightPlan, TdoaSpec, simulate_flight
from uwb_eskf.core.config import EskfConfig
from uwb_eskf.core.measurements import in_arrival_order
from uwb_eskf.core.runner import MeasurementRunner


@pytest.fixture(scope="session")
def anchors(config_dir):
    return load_anchors(config_dir / "anchors" / "util_0426.yaml")


@pytest.fixture(scope="session")
def anchor_positions(anchors):
    return {anchor_id: anchors.position_m(anchor_id) for anchor_id in anchors.ids}


@pytest.fixture
def config():
    return EskfConfig()


@pytest.fixture(scope="session")
def simulate_with(anchor_positions):
    """simulate_with(config, seed, plan=..., tdoa=...) → SimulatedFlight with that config's IMU noise."""

    def run(config, seed: int = 0, plan: FlightPlan | None = None, tdoa: TdoaSpec | None = None, **kwargs):
        return simulate_flight(anchor_positions, plan or FlightPlan(), tdoa or TdoaSpec(), config.imu_noise(),
                               config.lever_arm_m, np.random.default_rng(seed), **kwargs)

    return run


@pytest.fixture
def simulate(simulate_with, config):
    """simulate(seed, plan=..., tdoa=...) → SimulatedFlight with the default config's IMU noise."""

    def run(seed: int = 0, **kwargs):
        return simulate_with(config, seed, **kwargs)

    return run


@pytest.fixture
def split():
    """split(flight, at_s) → (before, from_at): the flight's IMU and TDOA cut at `at_s`."""

    def run(flight, at_s: float):
        def part(keep_imu, keep_tdoa):
            return dataclasses.replace(flight, imu=flight.imu[keep_imu], tdoa=flight.tdoa[keep_tdoa])

        imu_early, tdoa_early = flight.imu[:, 0] < at_s, flight.tdoa[:, 0] < at_s
        return part(imu_early, tdoa_early), part(~imu_early, ~tdoa_early)

    return run


@pytest.fixture
def feed():
    """feed(estimator, flight) runs the flight through a MeasurementRunner (stamp order, an
    output after every IMU sample); returns positions per IMU sample (NaN before tracking)."""

    def run(estimator, flight):
        runner = MeasurementRunner(estimator, output_rate_hz=1e9)
        positions = np.full((len(flight.imu), 3), np.nan)
        for output in (output for step in runner.run(in_arrival_order(flight.imu, flight.tdoa))
                       for output in step.outputs):
            positions[np.searchsorted(flight.imu[:, 0], output.time_s)] = output.position_m
        return positions

    return run
