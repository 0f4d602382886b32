"""System test: the README's `ros2` commands against the running nodes, with the real `ros2`
command (built from ../shared/ros2 by scripts/setup.sh) on this test's private DDS domain."""

from __future__ import annotations

import re
import shutil
import subprocess
import time

import pytest

from uwb_common.testing import executable_path

ODOMETRY_RATE_HZ = 420.0


def ros2(*arguments: str, timeout_s: float = 30.0) -> subprocess.CompletedProcess:
    path = shutil.which("ros2")
    if path is None:
        pytest.fail("no `ros2` command: scripts/setup.sh builds it from ../shared/ros2 (source env.sh)")
    return subprocess.run([path, *arguments], capture_output=True, text=True, timeout=timeout_s)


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
    player = subprocess.Popen([str(executable_path("uwb_eskf", "play")), str(util_data_dir / "0426-traj1.bag"),
                               "--profile", "util", "--wait-for", "imu", "--wait-for", "tdoa", "--start-offset", "2"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    try:
        # Past levelling and the first fix, then a window of rates.
        hz = subprocess.run(["timeout", "-s", "INT", "12", shutil.which("ros2") or "ros2", "topic", "hz",
                             "/odometry", "--window", "400"], capture_output=True, text=True, timeout=30)
    finally:
        player.terminate()
        player.wait(timeout=10)
    rates = [float(rate) for rate in re.findall(r"average rate: ([0-9.]+)", hz.stdout)]
    assert rates, hz.stdout + hz.stderr
    assert rates[-1] == pytest.approx(ODOMETRY_RATE_HZ, rel=0.15), hz.stdout


def test_ros2_param_get_shows_a_parameters_value(eskf_node):
    result = ros2("param", "get", "/eskf_node", "publish_rate_hz", "--no-daemon", "--timeout", "20")
    assert result.stdout.strip() == "Double value is: 420.0", result.stdout + result.stderr


def test_ros2_param_describe_shows_the_range_and_the_meaning(eskf_node):
    result = ros2("param", "describe", "/eskf_node", "tdoa_std_m", "--no-daemon", "--timeout", "20")
    assert "Type: double" in result.stdout and "Read only: true" in result.stdout, result.stdout + result.stderr
    assert re.search(r"Min value: 0\.0.*Max value: 10\.0", result.stdout, re.DOTALL), result.stdout


def test_ros2_param_set_of_a_read_only_parameter_is_refused_with_the_reason(eskf_node):
    result = ros2("param", "set", "/eskf_node", "publish_rate_hz", "100.0", "--no-daemon", "--timeout", "20")
    assert result.stderr.strip() == "Setting parameter failed: Trying to set a read-only parameter: publish_rate_hz.", (
        result.stdout + result.stderr)
    assert ros2("param", "get", "/eskf_node", "publish_rate_hz", "--no-daemon", "--timeout", "20").stdout.strip() == \
        "Double value is: 420.0"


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
