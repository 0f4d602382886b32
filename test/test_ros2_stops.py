"""System test: `ros2 launch uwb_bringup handheld.launch.py` (and placement.launch.py) and
`ros2 run` stop cleanly however a user stops them.

The real `ros2` command (built from ../shared/ros2 by scripts/setup.sh) runs the handheld:
lps_driver_node on a pty fed by the LPS emulator, eskf_node and anchor_publisher. It is
stopped as a terminal does: Ctrl-C (SIGINT to the whole process group: each node gets it, and
launch sends it once more), twice 0.2 s apart, and SIGINT to launch alone (launch passes it
on); and as a service manager without KillSignal=SIGINT does, SIGTERM to the group and then
SIGINT. Every node must exit 0 with no traceback and launch must say so, within 2 s — but
for SIGTERM, which upstream `ros2 launch` and `ros2 run` themselves die of at once (launch
cancels its run: "using SIGTERM can result in orphaned processes"; ros2run has no handler),
before they can report their nodes: then what is asserted is that the nodes, which got the
SIGTERM too, are gone within 2 s without a traceback (their exit status under SIGTERM,
alone or followed by SIGINT: test_node_shutdown.py). Hence the systemd unit's KillSignal=SIGINT.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import pathlib
import signal
import subprocess
import time

import numpy as np
import pytest
import yaml
from ament_index_python.packages import get_package_share_path
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry

from uwb_common.testing import executable_path, ros2_command

STOP_LIMIT_S = 2.0
LAUNCH_AFTER_A_SECOND_CTRL_C_S = 10.0
NODES = ("lps_driver_node", "eskf_node", "anchor_publisher")
# (delay after the previous signal s, to the whole group?, signal)
STOPS = {
    "ctrl_c": [(0.0, True, signal.SIGINT)],
    "ctrl_c_twice": [(0.0, True, signal.SIGINT), (0.2, True, signal.SIGINT)],
    "sigint_to_launch_alone": [(0.0, False, signal.SIGINT)],
    "sigterm_to_group_then_sigint": [(0.0, True, signal.SIGTERM), (0.2, True, signal.SIGINT)],
}
# What `ros2 launch` and `ros2 run` themselves exit with, by stop (upstream behaviour, above):
# they catch Ctrl-C only while their nodes run, so a second one that comes after ends them by it.
COMMAND_STATUSES = {"ctrl_c": (0,), "ctrl_c_twice": (0, -signal.SIGINT), "sigint_to_launch_alone": (0,),
                    "sigterm_to_group_then_sigint": (-signal.SIGTERM,)}


@pytest.fixture
def serial_link(tmp_path, config_dir):
    """A pty fed by the LPS emulator: the handheld's serial port."""
    link = tmp_path / "ttyLPS"
    emulator = subprocess.Popen(
        [str(executable_path("lps_driver", "lps_emulator")), "--link", str(link), "--protocol", "tdoa3",
         "--anchors", str(config_dir / "anchors" / "util_0426.yaml")],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert emulator.stdout.readline().startswith("ready"), "lps_emulator did not start"
    yield link
    emulator.terminate()
    emulator.wait(timeout=10)


def write_driver_params(tmp_path, config_dir, **changes) -> pathlib.Path:
    """The shipped driver parameters with `changes`."""
    parameters = yaml.safe_load((config_dir / "lps_driver.yaml").read_text())
    for node_parameters in parameters.values():
        node_parameters["ros__parameters"].update(changes)
    path = tmp_path / "lps_driver.yaml"
    path.write_text(yaml.safe_dump(parameters))
    return path


@pytest.fixture
def driver_params_file(tmp_path, config_dir):
    """Without the LSM9DS1 (no I2C bus on this machine)."""
    return write_driver_params(tmp_path, config_dir, imu_source="none")


def stop_launch(launch_file: str, arguments: list[str], nodes, stop: str, ros_probe, tmp_path) -> None:
    """`ros2 launch uwb_bringup <launch_file>` stopped by `stop`: every node finishes cleanly
    within 2 s, no traceback, and launch exits 0 (see below for a second Ctrl-C)."""
    twice = stop == "ctrl_c_twice"
    stopped = run_and_stop(
        [ros2_command(), "launch", "uwb_bringup", launch_file, *arguments], nodes, STOPS[stop], ros_probe, tmp_path,
        command_limit_s=LAUNCH_AFTER_A_SECOND_CTRL_C_S if twice else STOP_LIMIT_S + 1.0)
    output = stopped.output
    assert stopped.status in COMMAND_STATUSES[stop], f"ros2 launch exited {stopped.status}:\n{output}"
    assert "Traceback" not in output, output
    assert "has died" not in output, output
    if stopped.status == 0:
        assert output.count("process has finished cleanly") == len(nodes), output
    assert stopped.children_took_s <= STOP_LIMIT_S, f"the nodes stopped in {stopped.children_took_s:.2f} s:\n{output}"
    # After a second Ctrl-C upstream launch itself can take longer to exit than its nodes
    # (ros2/launch#207, #473): seen at > 3 s on a loaded machine, its nodes all clean.
    assert stopped.took_s <= (LAUNCH_AFTER_A_SECOND_CTRL_C_S if twice else STOP_LIMIT_S), (
        f"ros2 launch stopped in {stopped.took_s:.2f} s:\n{output}")


@pytest.mark.parametrize("stop", list(STOPS))
def test_the_handheld_launch_stops_cleanly(stop, serial_link, driver_params_file, ros_probe, tmp_path):
    stop_launch("handheld.launch.py", [f"port:={serial_link}", f"driver_params_file:={driver_params_file}"], NODES,
                stop, ros_probe, tmp_path)


@pytest.mark.parametrize("stop", list(STOPS))
def test_the_placement_launch_stops_cleanly(stop, ros_probe, tmp_path):
    stop_launch("placement.launch.py", [], ("placement_node",), stop, ros_probe, tmp_path)


def test_the_systemd_units_stop_stops_the_handheld_launch_cleanly(serial_link, driver_params_file, ros_probe,
                                                                   tmp_path):
    """`systemctl stop` as the installed unit applies it: its KillSignal to every process of
    the unit (KillMode=control-group, the default), then launch's own SIGINT to its nodes."""
    unit = (get_package_share_path("uwb_bringup") / "systemd" / "uwb-handheld.service").read_text()
    service = dict(line.split("=", 1) for line in unit.split("[Service]")[1].split("[")[0].splitlines()
                   if "=" in line and not line.startswith("#"))
    assert service.get("KillMode", "control-group") == "control-group"
    assert "ros2 launch uwb_bringup handheld.launch.py" in service["ExecStart"]
    kill_signal = signal.Signals[service["KillSignal"]]
    stopped = run_and_stop(
        [ros2_command(), "launch", "uwb_bringup", "handheld.launch.py", f"port:={serial_link}",
         f"driver_params_file:={driver_params_file}"], NODES, [(0.0, True, kill_signal)], ros_probe, tmp_path)
    output = stopped.output
    assert stopped.status == 0 and "Traceback" not in output, output
    assert output.count("process has finished cleanly") == len(NODES), output
    assert stopped.took_s <= min(STOP_LIMIT_S, float(service["TimeoutStopSec"])), output


# node -> (package, params file, parameters on top): each as the README runs it (the driver
# waiting for a sniffer that is not plugged in).
RUN_NODES = {
    "lps_driver_node": ("lps_driver", "lps_driver.yaml", ["port:=/tmp/no_such_lps_port", "imu_source:=none"]),
    "anchor_publisher": ("uwb_common", "anchor_publisher.yaml", []),
    "eskf_node": ("uwb_eskf", "eskf.yaml", ["anchors_file:=package://uwb_common/config/anchors/util_0426.yaml"]),
    "placement_node": ("uwb_placement", "placement.yaml", []),
}


@pytest.mark.parametrize("node", sorted(RUN_NODES))
@pytest.mark.parametrize("stop", ["ctrl_c", "ctrl_c_twice", "sigterm_to_group_then_sigint"])
def test_ros2_run_of_a_node_stops_cleanly(stop, node, config_dir, ros_probe, tmp_path):
    package, params_file, parameters = RUN_NODES[node]
    stopped = run_and_stop(
        [ros2_command(), "run", package, node, "--ros-args", "--params-file", str(config_dir / params_file),
         *(argument for parameter in parameters for argument in ("-p", parameter))], (node,), STOPS[stop],
        ros_probe, tmp_path)
    status, output = stopped.status, stopped.output
    # ros2 run reports a child that failed ("[ros2run]: Interrupt", "... exited with failure N").
    assert "[ros2run]" not in output and "Traceback" not in output, output
    assert status in COMMAND_STATUSES[stop], f"ros2 run exited {status}:\n{output}"
    assert stopped.children_took_s <= STOP_LIMIT_S, f"the node stopped in {stopped.children_took_s:.2f} s:\n{output}"
    assert stopped.took_s <= STOP_LIMIT_S, f"stopped in {stopped.took_s:.2f} s:\n{output}"


def test_the_handheld_launch_fails_with_the_drivers_reason_when_the_driver_cannot_run(
        serial_link, config_dir, ros_probe, tmp_path):
    no_imu_bus = write_driver_params(tmp_path, config_dir, imu_source="lsm9ds1", i2c_bus=255)
    log = (tmp_path / "output.log").open("w+")
    launch = subprocess.Popen([ros2_command(), "launch", "uwb_bringup", "handheld.launch.py", f"port:={serial_link}",
                               f"driver_params_file:={no_imu_bus}"],
                              stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        status = launch.wait(timeout=30)
    finally:
        if launch.poll() is None:
            os.killpg(launch.pid, signal.SIGKILL)
            launch.wait()
    output = _output(log)
    assert status == 1, output
    assert "configuration error: IMU (imu_source lsm9ds1, I2C bus 255)" in output, output
    assert "lps_driver_node exited with 2 (its reason above): nothing feeds the ESKF" in output, output
    assert "Traceback" not in output, output  # the other nodes, stopped while starting, included
    assert output.count("process has finished cleanly") == len(NODES) - 1, output


@dataclasses.dataclass(frozen=True)
class Stopped:
    status: int  # of the command (ros2 launch, ros2 run)
    took_s: float  # from the first signal to the command's exit
    children_took_s: float  # from the first signal until none of its children was left running
    output: str


def run_and_stop(command: list[str], nodes, stop, ros_probe, tmp_path, until=None, until_s: float = 0.0,
                 command_limit_s: float = STOP_LIMIT_S + 1.0) -> Stopped:
    """Start `command` in a process group of its own, wait for `nodes` (names, or full names
    when they start with /) in the graph and then for `until()` (or a second), deliver `stop`,
    and wait `command_limit_s` for the command to exit."""
    log = (tmp_path / "output.log").open("w+")
    process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)

    def in_graph() -> set[str]:
        names = ros_probe.node.get_node_names_and_namespaces()
        return {name for name, _ in names} | {f"{namespace.rstrip('/')}/{name}" for name, namespace in names}

    try:
        ros_probe.spin_until(lambda: in_graph() >= set(nodes) or process.poll() is not None, 30,
                             f"{', '.join(nodes)} in the graph")
        assert process.poll() is None, _output(log)
        if until is None:
            ros_probe.spin_for(1.0)  # running for a while
        else:
            ros_probe.spin_until(lambda: until() or process.poll() is not None, until_s, "what the test waits for")
        stopped_at_s = time.monotonic()
        for delay_s, to_group, signal_number in stop:
            time.sleep(delay_s)
            with contextlib.suppress(ProcessLookupError):  # a later signal after the group had gone
                (os.killpg if to_group else os.kill)(process.pid, signal_number)
        # Until the command and every process it started have gone (a command killed by the
        # signal leaves its nodes behind it, to be timed all the same).
        took_s = children_took_s = math.inf
        deadline_s = stopped_at_s + command_limit_s
        while time.monotonic() < deadline_s and math.inf in (took_s, children_took_s):
            now_s = time.monotonic()
            if took_s == math.inf and process.poll() is not None:
                took_s = now_s - stopped_at_s
            if children_took_s == math.inf and not _running_in_group(process.pid) - {process.pid}:
                children_took_s = now_s - stopped_at_s
            time.sleep(0.02)
        if took_s == math.inf:
            pytest.fail(f"{command[1]} still running {command_limit_s} s after the stop:\n{_output(log)}")
        if children_took_s == math.inf:
            pytest.fail(f"{command[1]} exited, its nodes still running {command_limit_s} s after the stop:\n"
                        f"{_output(log)}")
        return Stopped(process.returncode, took_s, children_took_s, _output(log))
    finally:
        with contextlib.suppress(ProcessLookupError):  # the group has gone: the usual case
            os.killpg(process.pid, signal.SIGKILL)
        process.wait()


def _running_in_group(group_id: int) -> set[int]:
    """The processes of a process group that have not exited (zombies are done)."""
    running = set()
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                state, _parent, group = pathlib.Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()[:3]
            except (OSError, ValueError):
                continue  # gone meanwhile
            if int(group) == group_id and state != "Z":
                running.add(int(entry))
    return running


def _brief(status: DiagnosticStatus) -> str:
    """A diagnostic status's message and its nonzero counts."""
    counts = ", ".join(f"{pair.key} {pair.value}" for pair in status.values if pair.value not in ("0", ""))
    return f"{status.message} ({counts})" if counts else status.message


def _output(log) -> str:
    log.flush()
    log.seek(0)
    return log.read()


# The agents' routes: the launch's namespacing is tested, not the machine's capacity (the
# five-agent system test, test_eskf_live.py, measures that) nor positioning.
AGENT_ROUTES = ("trajectory", "cafeteria_loop", "hallway_out_and_back", "counter_to_hallway", "cafeteria_west")
AGENTS = len(AGENT_ROUTES)
ODOMETRY_EACH = 50
# Standing still before walking. Ten nodes starting on a machine short of CPU level late: with
# 3 s, hallway_out_and_back's estimator was still waiting for its first fix when the walk began
# and found none in the hallway (2 of 5 runs here with two busy processes; with 8 s, 0 of 4).
AGENTS_HOLD_S = 8.0


@pytest.fixture(scope="module")
def cafeteria(tmp_path_factory, config_dir):
    """The cafeteria's environment and anchors designed for all its routes (placement optimize)."""
    environment = config_dir / "environments" / "cafeteria_hallway.yaml"
    directory = tmp_path_factory.mktemp("cafeteria_design")
    design = directory / "design.yaml"
    subprocess.run([str(executable_path("uwb_placement", "placement")), "optimize", "--environment",
                    str(environment), "--samples", "all_routes", "--max-anchors", "10", "--seed", "0",
                    "--restarts", "3", "--output", str(design), "--report", str(directory / "design.json")],
                   check=True, capture_output=True, timeout=120)
    return environment, design


@contextlib.contextmanager
def handhelds_walking(cafeteria, routes, imu_rate_hz: float, tmp_path, ros_probe, hold_s: float = 3.0):
    """handheld_emulator: a sniffer on a pty (tmp_path/lps_<i>) and an IMU (agent_<i>/imu) per
    route, standing `hold_s` before walking; yields it and its output log once every pty
    exists, for the drivers to open."""
    environment, design = cafeteria
    log = (tmp_path / "emulator.log").open("w+")
    emulator = subprocess.Popen(
        [str(executable_path("uwb_evaluation", "handheld_emulator")), "--environment", str(environment),
         "--anchors", str(design), *(a for route in routes for a in ("--route", route)),
         "--link", str(tmp_path / "lps_{index}"), "--imu-rate-hz", str(imu_rate_hz), "--hold-s", str(hold_s)],
        stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        ros_probe.spin_until(lambda: all((tmp_path / f"lps_{index}").exists() for index in range(len(routes))), 60,
                             "the emulator's ptys")
        yield emulator, log
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(emulator.pid, signal.SIGINT)
        emulator.wait(timeout=10)


HANDHELD_RATE_HZ = 420.0


def test_the_handheld_launch_gives_odometry_at_420_hz_and_diagnostics_ok_once_tracking(
        cafeteria, driver_params_file, ros_probe, tmp_path):
    """One handheld walking the route the layout was designed for into `ros2 launch uwb_bringup
    handheld.launch.py`, its IMU at 420 Hz: the odometry comes at that rate and the estimator
    reports OK ("tracking") on /diagnostics."""
    stamps_s, estimator_levels = [], []
    ros_probe.node.create_subscription(
        Odometry, "/agent_0/odometry",
        lambda m: stamps_s.append(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9), 1000)
    ros_probe.node.create_subscription(
        DiagnosticArray, "/diagnostics", lambda array: estimator_levels.extend(
            status.level for status in array.status if status.name == "/agent_0/eskf_node: estimator"), 100)
    tracking = 3.0 * HANDHELD_RATE_HZ
    with handhelds_walking(cafeteria, ["trajectory"], HANDHELD_RATE_HZ, tmp_path, ros_probe) as (emulator,
                                                                                                 emulator_log):
        stopped = run_and_stop(
            [ros2_command(), "launch", "uwb_bringup", "handheld.launch.py", "namespace:=agent_0",
             f"port:={tmp_path / 'lps_0'}", f"anchors_file:={cafeteria[1]}",
             f"driver_params_file:={driver_params_file}"],
            ["/agent_0/eskf_node", "/agent_0/lps_driver_node"], STOPS["ctrl_c"], ros_probe, tmp_path,
            until=lambda: (len(stamps_s) >= tracking and DiagnosticStatus.OK in estimator_levels)
            or emulator.poll() is not None, until_s=90.0)
    assert len(stamps_s) >= tracking, f"{len(stamps_s)} odometry; emulator: {_output(emulator_log)}"
    assert DiagnosticStatus.OK in estimator_levels, estimator_levels
    last_second = np.array(stamps_s[-int(HANDHELD_RATE_HZ):])
    assert (len(last_second) - 1) / (last_second[-1] - last_second[0]) == pytest.approx(HANDHELD_RATE_HZ, rel=0.1)
    assert stopped.status == 0 and "Traceback" not in stopped.output, stopped.output


@pytest.mark.timeout(240)  # ten nodes starting, a walk of 8 + 34 s, up to 90 s for the odometry, the stop
def test_the_multi_agent_launch_gives_every_agent_its_estimate_in_its_namespace(
        cafeteria, driver_params_file, ros_probe, tmp_path):
    """Handhelds walking the cafeteria's routes (handheld_emulator: a sniffer on a pty and an
    IMU each) into `ros2 launch uwb_bringup multi_agent.launch.py agents:=5`, one per route of
    the environment."""
    odometry = {index: [] for index in range(AGENTS)}
    for index in range(AGENTS):
        ros_probe.node.create_subscription(Odometry, f"/agent_{index}/odometry", odometry[index].append, 100)
    said = {}  # what each agent's estimator and TDOA input last said on /diagnostics, for a failure's message
    ros_probe.node.create_subscription(DiagnosticArray, "/diagnostics", lambda array: said.update(
        (status.name, _brief(status)) for status in array.status
        if status.name.endswith(("eskf_node: estimator", "eskf_node: tdoa"))), 100)
    with handhelds_walking(cafeteria, AGENT_ROUTES, 200.0, tmp_path, ros_probe, AGENTS_HOLD_S) as (emulator,
                                                                                               emulator_log):
        stopped = run_and_stop(
            [ros2_command(), "launch", "uwb_bringup", "multi_agent.launch.py", f"agents:={AGENTS}",
             f"port_pattern:={tmp_path / 'lps_{index}'}", f"anchors_file:={cafeteria[1]}",
             f"driver_params_file:={driver_params_file}"],
            [f"/agent_{index}/eskf_node" for index in range(AGENTS)], STOPS["ctrl_c"], ros_probe, tmp_path,
            until=lambda: all(len(messages) >= ODOMETRY_EACH for messages in odometry.values())
            or emulator.poll() is not None, until_s=90.0)
    counts = {f"agent_{index}": len(messages) for index, messages in odometry.items()}
    assert min(counts.values()) >= ODOMETRY_EACH, (f"odometry per agent {counts}; estimators: {said}; "
                                                   f"emulator: {_output(emulator_log)}")
    assert {m.header.frame_id for messages in odometry.values() for m in messages} == {"map"}
    assert stopped.status == 0 and "Traceback" not in stopped.output, stopped.output
