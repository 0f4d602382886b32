"""System test: the README's `ros2` commands against the running nodes, with the real `ros2`
command (built from ../shared/ros2 by scripts/setup.sh) on this test's private DDS domain."""

from __future__ import annotations

import os
import pathlib
import re
import signal
import statistics
import subprocess
import time

import pytest
from visualization_msgs.msg import MarkerArray

from uwb_common.ros.qos import LATCHED
from uwb_common.testing import executable_path, ros2_command

ODOMETRY_RATE_HZ = 420.0


def ros2(*arguments: str, timeout_s: float = 30.0) -> subprocess.CompletedProcess:
    return subprocess.run([ros2_command(), *arguments], capture_output=True, text=True, timeout=timeout_s)


@pytest.fixture(scope="module", autouse=True)
def no_daemon_left_behind():
    """`ros2 topic` and `ros2 service` start the ros2 daemon (on this test's domain): stopped after."""
    yield
    ros2("daemon", "stop")


@pytest.fixture
def eskf_node(launch_node, config_dir, util_data_dir):
    return launch_node("uwb_eskf", "eskf_node", {"anchors_file": str(util_data_dir / "anchors_0426.yaml")},
                       params_files=[config_dir / "eskf.yaml"])


def test_ros2_topic_hz_shows_the_odometry_at_its_rate_on_a_real_flight(eskf_node, util_data_dir):
    eskf_node.wait_for_output("odometry at")
    player = subprocess.Popen([str(executable_path("uwb_bag", "play")), str(util_data_dir / "0426-traj1.bag"),
                               "--profile", "util", "--wait-for", "imu", "--wait-for", "tdoa", "--start-offset", "2"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    try:
        # Past levelling and the first fix, then a window of rates.
        hz = subprocess.run(["timeout", "-s", "INT", "12", ros2_command(), "topic", "hz",
                             "/odometry", "--window", "400"], capture_output=True, text=True, timeout=30)
    finally:
        player.terminate()
        player.wait(timeout=10)
    rates = [float(rate) for rate in re.findall(r"average rate: ([0-9.]+)", hz.stdout)]
    assert rates, hz.stdout + hz.stderr
    # The typical window, not the last: on the CI machine a CPU hiccup of the graph's last
    # seconds gave 396, 354, 305 Hz after five windows at 418-422 Hz.
    assert statistics.median(rates) == pytest.approx(ODOMETRY_RATE_HZ, rel=0.15), hz.stdout


def test_ros2_param_set_of_a_read_only_parameter_is_refused_with_the_reason(eskf_node):
    result = param("set", "/eskf_node", "publish_rate_hz", "100.0")
    assert result.stderr.strip() == "Setting parameter failed: Trying to set a read-only parameter: publish_rate_hz.", (
        result.stdout + result.stderr)
    assert param("get", "/eskf_node", "publish_rate_hz").stdout.strip() == "Double value is: 420.0"


def test_ros2_param_set_of_a_runtime_parameter_is_applied_at_once(launch_node, ros_probe, config_dir):
    """anchor_publisher's marker size: accepted, and the markers are published again at it."""
    launch_node("uwb_common", "anchor_publisher", params_files=[config_dir / "anchor_publisher.yaml"])
    sizes: list[float] = []
    ros_probe.node.create_subscription(MarkerArray, "anchor_markers",
                                       lambda markers: sizes.append(markers.markers[0].scale.x), LATCHED)
    ros_probe.spin_until(lambda: sizes, 20.0, "the anchor markers")
    result = param("set", "/anchor_publisher", "marker_scale_m", "0.5")
    assert result.stdout.strip() == "Set parameter successful", result.stdout + result.stderr
    ros_probe.spin_until(lambda: sizes[-1] == 0.5, 10.0, "markers at the new size")


def test_ros2_param_set_outside_a_parameters_range_is_refused_with_the_range(launch_node, config_dir):
    node = launch_node("uwb_common", "anchor_publisher", params_files=[config_dir / "anchor_publisher.yaml"])
    node.wait_for_output("publishing")
    result = param("set", "/anchor_publisher", "marker_scale_m", "5.0")
    assert result.stderr.strip() == ("Setting parameter failed: Parameter marker_scale_m out of range "
                                     "Min: 0.01, Max: 2.0, value: 5.0"), result.stdout + result.stderr


def test_ros2_service_call_reset_answers_the_reset(eskf_node):
    eskf_node.wait_for_output("estimator started")
    result = ros2("service", "call", "/reset", "std_srvs/srv/Trigger")
    assert "success=True" in result.stdout, result.stdout + result.stderr


def test_ros2_node_info_lists_the_estimators_topics_and_services(eskf_node):
    eskf_node.wait_for_output("odometry at")
    deadline_s = time.monotonic() + 20.0
    # Without the daemon each call discovers the graph anew: until it has, the node is "not found".
    while "Unable to find node" in (result := ros2("node", "info", "/eskf_node", "--no-daemon")).stderr:
        assert time.monotonic() < deadline_s, result.stderr
    for name in ("/imu: sensor_msgs/msg/Imu", "/tdoa: uwb_tdoa_msgs/msg/Tdoa", "/odometry: nav_msgs/msg/Odometry",
                 "/reset: std_srvs/srv/Trigger", "/set_pose: uwb_tdoa_msgs/srv/SetPose"):
        assert name in result.stdout, result.stdout + result.stderr


@pytest.mark.parametrize(("interface", "field"), [
    ("uwb_tdoa_msgs/msg/Tdoa", "distance_diff"),
    ("uwb_tdoa_msgs/msg/TdoaInnovation", "mahalanobis_distance"),
    ("uwb_tdoa_msgs/srv/SetPose", "pose"),
])
def test_ros2_interface_show_shows_the_projects_interfaces(interface, field):
    result = ros2("interface", "show", interface)
    assert result.returncode == 0 and field in result.stdout, result.stdout + result.stderr


def test_ros2_service_call_set_pose_sets_the_pose(eskf_node):
    eskf_node.wait_for_output("estimator started")
    pose = ("{pose: {header: {frame_id: map}, "
            "pose: {pose: {position: {x: 1.0, y: 2.0, z: 0.5}, orientation: {w: 1.0}}}}}")
    result = ros2("service", "call", "/set_pose", "uwb_tdoa_msgs/srv/SetPose", pose)
    assert "success=True" in result.stdout, result.stdout + result.stderr


@pytest.fixture(scope="module")
def placement_launch(tmp_path_factory):
    """`ros2 launch uwb_bringup placement.launch.py` as the README starts it; Ctrl-C after."""
    log = (tmp_path_factory.mktemp("placement_launch") / "launch.log").open("w+")
    launch = subprocess.Popen([ros2_command(), "launch", "uwb_bringup", "placement.launch.py"], stdout=log,
                              stderr=subprocess.STDOUT, start_new_session=True)
    yield launch, log
    os.killpg(launch.pid, signal.SIGINT)
    try:
        launch.wait(timeout=10)
    except subprocess.TimeoutExpired:
        os.killpg(launch.pid, signal.SIGKILL)
        launch.wait()


def launch_output(log) -> str:
    log.seek(0)
    return log.read()


ARENA_ANCHORS = ", ".join(f"{{id: {k}, position: {{x: {x}, y: {y}, z: {z}}}}}" for k, (x, y, z) in enumerate(
    [(-3.0, -4.0, 0.2), (4.0, -4.0, 2.8), (4.0, 3.5, 0.2), (-3.0, 3.5, 2.8), (0.5, -4.0, 1.5), (0.5, 3.5, 1.5)]))
ARENA_REQUEST = (f"{{environment: util_arena, anchors: [{ARENA_ANCHORS}], pairs: ring, "
                 f"sample_set: flight_volume_corners}}")


def test_ros2_service_call_evaluate_placement_answers_with_the_bound(placement_launch):
    launch, log = placement_launch
    result = ros2("service", "call", "/evaluate_placement", "uwb_tdoa_msgs/srv/EvaluatePlacement", ARENA_REQUEST,
                  timeout_s=60.0)
    assert launch.poll() is None, launch_output(log)
    assert "success=True" in result.stdout and "mean bound" in result.stdout, result.stdout + result.stderr


@pytest.mark.timeout(300)  # a 37 s search here, within placement.yaml's 120 s budget
def test_ros2_run_placement_client_optimize_shows_the_goals_feedback_and_succeeds(placement_launch, tmp_path):
    """The action through the project's client: the ros2 command built here has no `ros2
    action` (../shared/ros2 lacks ros2action; `ros2 action send_goal` is Pi-only)."""
    launch, log = placement_launch
    output = tmp_path / "designed.yaml"
    result = ros2("run", "uwb_placement", "placement_client", "optimize", "--environment", "cafeteria_hallway",
                  "--target", "0.2", "--output", str(output), timeout_s=300.0)
    assert launch.poll() is None, launch_output(log)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "searches done" in result.stdout and "meets the 0.20 m target" in result.stdout, result.stdout
    assert output.is_file()


def evaluated_mean_rmse_m() -> float:
    result = ros2("service", "call", "/evaluate_placement", "uwb_tdoa_msgs/srv/EvaluatePlacement", ARENA_REQUEST,
                  timeout_s=60.0)
    match = re.search(r"mean_rmse=([0-9.e+-]+)", result.stdout)
    assert match, result.stdout + result.stderr
    return float(match.group(1))


def test_ros2_param_set_of_placement_nodes_sigma_applies_to_the_next_request(placement_launch):
    """Without obstacles the bound scales with the TDOA noise: twice sigma_m, twice the bound."""
    before_m = evaluated_mean_rmse_m()
    try:
        result = param("set", "/placement_node", "sigma_m", "0.2")
        assert result.stdout.strip() == "Set parameter successful", result.stdout + result.stderr
        assert evaluated_mean_rmse_m() == pytest.approx(2.0 * before_m, rel=1e-6)
    finally:
        param("set", "/placement_node", "sigma_m", "0.1")


COMMAND_LINE_TOOLS = [("lps_driver", "lps_emulator"), ("uwb_eskf", "replay"), ("uwb_bag", "play"),
                      ("uwb_bag", "record"), ("uwb_evaluation", "uwb-evaluate"),
                      ("uwb_evaluation", "handheld_emulator"), ("uwb_placement", "placement"),
                      ("uwb_placement", "placement_client")]
NODE_EXECUTABLES = [("lps_driver", "lps_driver_node"), ("uwb_common", "anchor_publisher"),
                    ("uwb_eskf", "eskf_node"), ("uwb_placement", "placement_node")]


def test_ros2_pkg_executables_lists_every_executable_of_the_project():
    """What the README runs with `ros2 run` on the Pi (nodes: test_ros2_stops.py)."""
    result = ros2("pkg", "executables")  # of every package installed
    ours = {package for package, _ in COMMAND_LINE_TOOLS + NODE_EXECUTABLES} | {"uwb_bringup", "uwb_tdoa_msgs"}
    listed = sorted(tuple(line.split()) for line in result.stdout.splitlines() if line.split()[0] in ours)
    assert listed == sorted(COMMAND_LINE_TOOLS + NODE_EXECUTABLES), result.stdout + result.stderr


@pytest.mark.parametrize(("package", "executable"), COMMAND_LINE_TOOLS, ids=[e for _, e in COMMAND_LINE_TOOLS])
def test_ros2_run_of_a_command_line_tool_shows_its_usage(package, executable):
    result = ros2("run", package, executable, "--help")
    assert result.returncode == 0 and result.stdout.startswith(f"usage: {executable}"), result.stdout + result.stderr


@pytest.mark.parametrize(("package", "installed"), [
    ("uwb_bringup", "systemd/uwb-handheld.service"),  # sudo cp $(ros2 pkg prefix uwb_bringup)/share/...
    ("uwb_common", "config/dds/fastdds_loopback.xml"),  # FASTRTPS_DEFAULT_PROFILES_FILE=$(ros2 pkg prefix ...
])
def test_ros2_pkg_prefix_finds_the_files_the_readme_names_under_it(package, installed):
    prefix = ros2("pkg", "prefix", package).stdout.strip()
    assert (pathlib.Path(prefix) / "share" / package / installed).is_file(), prefix


def test_ros2_topic_echo_diagnostics_shows_the_estimators_status(eskf_node):
    eskf_node.wait_for_output("odometry at")
    result = ros2("topic", "echo", "--once", "/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", timeout_s=60.0)
    assert "name: '/eskf_node: imu'" in result.stdout and "hardware_id: /eskf_node" in result.stdout, (
        result.stdout + result.stderr)


# node -> (package, params file, parameters on top, a parameter, its value as `ros2 param get` shows it, range)
EVERY_NODE = {
    "lps_driver_node": ("lps_driver", "lps_driver.yaml", {"port": "/tmp/no_such_lps_port", "imu_source": "none"},
                        "max_clock_offset_ppm", "Double value is: 50.0", (1.0, 500.0)),
    "anchor_publisher": ("uwb_common", "anchor_publisher.yaml", {}, "marker_scale_m", "Double value is: 0.2",
                         (0.01, 2.0)),
    "eskf_node": ("uwb_eskf", "eskf.yaml", {"anchors_file": "package://uwb_common/config/anchors/util_0426.yaml"},
                  "publish_rate_hz", "Double value is: 420.0", (1.0, 5000.0)),
    "placement_node": ("uwb_placement", "placement.yaml", {}, "sigma_m", "Double value is: 0.1", (0.001, 2.0)),
}


@pytest.fixture(params=sorted(EVERY_NODE))
def any_node(request, launch_node, config_dir):
    """Each node with its shipped params file (the driver waiting for a sniffer not plugged in)."""
    package, params_file, parameters, *described = EVERY_NODE[request.param]
    launch_node(package, request.param, parameters, params_files=[config_dir / params_file])
    return request.param, described


def param(*arguments: str) -> subprocess.CompletedProcess:
    """`ros2 param ...` without the daemon: each call discovers the graph anew, so it retries
    while the node is not found yet."""
    deadline_s = time.monotonic() + 30.0
    while "Node not found" in (result := ros2("param", *arguments, "--no-daemon", "--timeout", "20",
                                              timeout_s=60.0)).stdout + \
            result.stderr and time.monotonic() < deadline_s:
        time.sleep(0.5)
    return result


def test_ros2_param_get_shows_each_nodes_value(any_node):
    node, (name, shown, _) = any_node
    result = param("get", f"/{node}", name)
    assert result.stdout.strip() == shown, result.stdout + result.stderr


def test_ros2_param_describe_shows_each_nodes_range(any_node):
    node, (name, _, (low, high)) = any_node
    result = param("describe", f"/{node}", name)
    assert "Type: double" in result.stdout and "Description: " in result.stdout, result.stdout + result.stderr
    assert f"Min value: {low}" in result.stdout and f"Max value: {high}" in result.stdout, result.stdout
