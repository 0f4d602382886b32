"""Fixtures for the lps_driver unit tests: emulated radio worlds over the UTIL constellation, a pty device."""

import pathlib

import pytest

from lps_driver.emulator.pty_device import PtyDevice
from lps_driver.emulator.radio import CircleTrajectory, RadioScenario, RadioWorld, positions_by_id
from uwb_common.core.anchors import load_anchors

UTIL_ANCHORS = pathlib.Path(__file__).resolve().parents[3] / "config" / "anchors" / "util_0426.yaml"


@pytest.fixture(scope="session")
def anchors_m() -> dict[int, tuple[float, float, float]]:
    return positions_by_id(load_anchors(UTIL_ANCHORS))


@pytest.fixture
def make_world(anchors_m):
    """make_world(protocol, **RadioScenario fields): a tag circling slowly inside the constellation."""

    def make(protocol: str, **scenario) -> RadioWorld:
        scenario.setdefault("trajectory", CircleTrajectory((0.3, -0.2, 1.2), 1.0, 0.1))
        return RadioWorld(RadioScenario(anchor_positions_m=anchors_m, protocol=protocol, **scenario))

    return make


@pytest.fixture
def device(tmp_path):
    """The emulated node's USB port: a pseudo-terminal behind tmp_path/ttyLPS."""
    device = PtyDevice(tmp_path / "ttyLPS")
    yield device
    device.close()
