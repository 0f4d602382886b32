"""System tests: helpers shared by the tests in this folder."""

import pathlib
import subprocess
import sys

import pytest

from uwb_common.core.ros_environment import require_loopback

PEERS = pathlib.Path(__file__).parent / "peers"


@pytest.fixture
def start_peer():
    """start_peer(name): the peer test/peers/<name>.py in its own process once it printed
    "ready"; every peer started is stopped after the test."""
    started: list[subprocess.Popen] = []

    def start(name: str) -> subprocess.Popen:
        require_loopback()
        process = subprocess.Popen([sys.executable, str(PEERS / f"{name}.py")], stdout=subprocess.PIPE,
                                   stderr=subprocess.STDOUT, text=True)
        started.append(process)
        assert process.stdout.readline().strip() == "ready", f"the {name} peer did not start"
        return process

    yield start
    for process in started:
        process.terminate()
        process.wait(timeout=10)


@pytest.fixture
def tdoa_echo_peer(start_peer):
    return start_peer("tdoa_echo")
