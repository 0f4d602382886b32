"""pytest plugin: every test process gets loopback-only DDS and a ROS_DOMAIN_ID of its own.

Fixtures:
- `ros_probe`: a RosProbe (test-side node) torn down after the test.
- `launch_node(package, executable, parameters=None, params_files=(), ...)`: starts an
  installed executable with the given parameters written to a params file; every process
  is stopped after the test and its output is printed when the test failed.
- `busy_processes(count)`: starts `count` processes that each keep a core busy until the test
  ends (a load test: the live graph when the machine is short of CPU).
"""

from __future__ import annotations

import pathlib

import pytest

from uwb_common.core.ros_environment import enforce_loopback_environment, require_loopback
from uwb_common.processes import BusyProcesses, ProcessLauncher
from uwb_common.testing.probe import RosProbe

_DOMAIN_KEY = pytest.StashKey[int]()
_FAILED_KEY = pytest.StashKey[bool]()


def pytest_configure(config: pytest.Config) -> None:
    # Before any test imports rclpy or starts a child process, both of which read these.
    config.stash[_DOMAIN_KEY] = enforce_loopback_environment()


def pytest_report_header(config: pytest.Config) -> str:
    return f"ROS: ROS_DOMAIN_ID={config.stash[_DOMAIN_KEY]}, discovery range LOCALHOST"


@pytest.hookimpl(wrapper=True, tryfirst=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo):
    report = yield
    if report.when == "call" and report.failed:
        item.stash[_FAILED_KEY] = True
    return report


@pytest.fixture
def ros_probe():
    require_loopback()
    probe = RosProbe()
    yield probe
    probe.close()


@pytest.fixture
def launch_node(tmp_path: pathlib.Path, request: pytest.FixtureRequest):
    launcher = ProcessLauncher(tmp_path)
    yield launcher
    failed = request.node.stash.get(_FAILED_KEY, False)
    for process in launcher.processes:
        process.stop()
        if failed:
            print(f"--- output of {' '.join(process.command)} ---\n{process.output()}")


@pytest.fixture
def busy_processes():
    started: list[BusyProcesses] = []

    def start(count: int) -> BusyProcesses:
        started.append(BusyProcesses(count))
        return started[-1]

    yield start
    for processes in started:
        processes.close()
