"""System tests: helpers shared by the tests in this folder."""

import pathlib
import subprocess
import sys

import pytest

from uwb_common.core.ros_environment import require_loopback

PEERS = pathlib.Path(__file__).parent / "peers"


@pytest.fixture
def tdoa_echo_peer():
    """The tdoa_echo peer in its own process, stopped after the test."""
    require_loopback()
    process = subprocess.Popen(
        [sys.executable, str(PEERS / "tdoa_echo.py")], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    assert process.stdout.readline().strip() == "ready", "tdoa_echo peer did not start"
    yield process
    process.terminate()
    process.wait(timeout=10)
