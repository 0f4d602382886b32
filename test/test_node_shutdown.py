"""System test: every node executable stops on SIGINT and on SIGTERM within 2 s, exit 0, every time.

Several instances of a node run at once (each under its own name) and are signalled at
random moments after they joined the graph: idle, serving, or streaming data.
"""

from __future__ import annotations

import contextlib
import pathlib
import random
import signal
import subprocess
import time

import pytest

from uwb_common.testing import executable_path

INSTANCES = 6   # per signal, at once
STOP_LIMIT_S = 2.0


@pytest.fixture
def serial_link(tmp_path, config_dir):
    """A pty fed by the LPS emulator: a live serial port for the drivers to read."""
    link = tmp_path / "ttyLPS"
    emulator = subprocess.Popen(
        [str(executable_path("lps_driver", "lps_emulator")), "--link", str(link), "--protocol", "tdoa3",
         "--anchors", str(config_dir / "anchors" / "util_0426.yaml"), "--truth", str(tmp_path / "truth.jsonl")],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert emulator.stdout.readline().startswith("ready"), "lps_emulator did not start"
    yield link
    emulator.terminate()
    emulator.wait(timeout=10)


def node_commands(config_dir, util_data_dir, serial_link):
    """(package, executable, arguments before --ros-args, ROS arguments) of each node to stop."""
    return {
        "anchor_publisher": ("uwb_common", "anchor_publisher", [],
                             ["--params-file", str(config_dir / "anchor_publisher.yaml")]),
        "placement_node": ("uwb_placement", "placement_node", [],
                           ["--params-file", str(config_dir / "placement.yaml")]),
        "eskf_node": ("uwb_eskf", "eskf_node", [],
                      ["--params-file", str(config_dir / "eskf.yaml"),
                       "-p", f"anchors_file:={util_data_dir / 'anchors_0426.yaml'}"]),
        "lps_driver_node": ("lps_driver", "lps_driver_node", [],
                            ["--params-file", str(config_dir / "lps_driver.yaml"),
                             "-p", f"port:={serial_link}", "-p", "imu_source:=none"]),
        "play": ("uwb_bag", "play", [str(util_data_dir / "0426-traj1.bag"), "--profile", "util", "--loop"], []),
    }


# The signals a stop delivers, the later ones a random 0–0.2 s after the first: a terminal's
# Ctrl-C (pressed twice, or reaching a node under launch, which signals it again) and
# systemd's stop of a launch (SIGTERM to every process, then launch's SIGINT).
STOPS = {"SIGINT": (signal.SIGINT,), "SIGTERM": (signal.SIGTERM,), "SIGINT_twice": (signal.SIGINT, signal.SIGINT),
         "SIGTERM_then_SIGINT": (signal.SIGTERM, signal.SIGINT)}


@pytest.mark.parametrize("node", ["anchor_publisher", "placement_node", "eskf_node", "lps_driver_node", "play"])
@pytest.mark.parametrize("stop", list(STOPS))
def test_node_exits_0_within_2_s_of_the_signal_every_time(
        node, stop, launch_node, ros_probe, config_dir, util_data_dir, request):
    serial_link = request.getfixturevalue("serial_link") if node == "lps_driver_node" else None
    package, executable, arguments, ros_arguments = node_commands(config_dir, util_data_dir, serial_link)[node]
    # A namespace each: the shipped params files apply to /**/<node>.
    expected = {(executable, f"/instance_{index}") for index in range(INSTANCES)}
    processes = [launch_node(package, executable, arguments=arguments,
                             ros_arguments=[*ros_arguments, "-r", f"__ns:={namespace}"]) for _, namespace in expected]
    ros_probe.spin_until(lambda: expected <= set(ros_probe.node.get_node_names_and_namespaces())
                         or any(process.returncode is not None for process in processes), 30,
                         f"all {INSTANCES} {executable} instances in the graph")
    for process in processes:
        assert process.returncode is None, f"{executable} exited before the signal:\n{process.output()}"
    signalled_at_s = {}
    start_s = time.monotonic()
    rng = random.Random(stop)
    signals = sorted((rng.uniform(0.0, 0.5), index) for index in range(len(processes)))
    for first_s, index in list(signals):  # the later signals of each stop, 0–0.2 s after its first
        signals.extend((first_s + rng.uniform(0.0, 0.2) * k, index) for k in range(1, len(STOPS[stop])))
    sent = [0] * len(processes)
    for delay_s, index in sorted(signals):
        ros_probe.spin_for(start_s + delay_s - time.monotonic())
        process = processes[index]
        with contextlib.suppress(ProcessLookupError):  # a later signal after the node had gone
            process.send_signal(STOPS[stop][sent[index]])
        signalled_at_s.setdefault(process, time.monotonic())
        sent[index] += 1
    for process in processes:
        remaining_s = signalled_at_s[process] + STOP_LIMIT_S - time.monotonic()
        try:
            status = process.wait(timeout_s=max(remaining_s, 0.01))
        except subprocess.TimeoutExpired:
            pytest.fail(f"{executable} still running {STOP_LIMIT_S} s after the signal:\n{process.output()}")
        assert status == 0, f"{executable} exited {status}:\n{process.output()}"
        assert "Traceback" not in process.output(), process.output()


# Loaded by a program's own imports, never by the interpreter's start-up: once one is mapped,
# the program is importing (what a console script does before main()).
IMPORTED_LIBRARIES = ("_multiarray_umath", "_rclpy_pybind11")


@pytest.mark.parametrize("node", ["anchor_publisher", "placement_node", "eskf_node", "lps_driver_node", "play"])
def test_node_signalled_while_still_importing_exits_0_without_a_traceback(
        node, launch_node, config_dir, util_data_dir, request):
    """As when a launch fails at start-up and stops its other nodes: SIGINT while a node is
    still importing (a random 0–0.3 s after its first imported library loaded)."""
    serial_link = request.getfixturevalue("serial_link") if node == "lps_driver_node" else None
    package, executable, arguments, ros_arguments = node_commands(config_dir, util_data_dir, serial_link)[node]
    rng = random.Random(node)
    processes = []
    for index in range(INSTANCES):
        process = launch_node(package, executable, arguments=arguments,
                              ros_arguments=[*ros_arguments, "-r", f"__ns:=/starting_{index}"])
        _wait_until_importing(process)
        time.sleep(rng.uniform(0.0, 0.3))
        process.send_signal(signal.SIGINT)
        processes.append(process)
    for process in processes:
        try:
            status = process.wait(timeout_s=STOP_LIMIT_S)
        except subprocess.TimeoutExpired:
            pytest.fail(f"{executable} still running {STOP_LIMIT_S} s after the signal:\n{process.output()}")
        assert (status, "Traceback" in process.output()) == (0, False), process.output()


def _wait_until_importing(process, timeout_s: float = 10.0) -> None:
    deadline_s = time.monotonic() + timeout_s
    while time.monotonic() < deadline_s:
        with contextlib.suppress(FileNotFoundError, ProcessLookupError):
            maps = pathlib.Path(f"/proc/{process.pid}/maps").read_text()
            if any(library in maps for library in IMPORTED_LIBRARIES):
                return
        time.sleep(0.005)
    pytest.fail(f"{process.command[0]} loaded none of {IMPORTED_LIBRARIES} in {timeout_s} s:\n{process.output()}")


def test_play_signalled_while_opening_its_bags_exits_0_without_a_traceback(launch_node, util_data_dir):
    """Reading a bag's index takes a while (0.2–0.5 s here): SIGINT as soon as the bag is open."""
    bag = util_data_dir / "0426-traj1.bag"
    process = launch_node("uwb_bag", "play", arguments=[str(bag), "--profile", "util"])
    deadline_s = time.monotonic() + 10.0
    while not _has_open(process.pid, bag):
        assert time.monotonic() < deadline_s, f"play did not open {bag} in 10 s:\n{process.output()}"
        time.sleep(0.001)
    process.send_signal(signal.SIGINT)
    try:
        status = process.wait(timeout_s=STOP_LIMIT_S)
    except subprocess.TimeoutExpired:
        pytest.fail(f"play still running {STOP_LIMIT_S} s after the signal:\n{process.output()}")
    assert (status, "Traceback" in process.output()) == (0, False), process.output()


def _has_open(pid: int, path: pathlib.Path) -> bool:
    with contextlib.suppress(FileNotFoundError, ProcessLookupError):
        for descriptor in pathlib.Path(f"/proc/{pid}/fd").iterdir():
            with contextlib.suppress(FileNotFoundError):
                if descriptor.readlink() == path.resolve():
                    return True
    return False
