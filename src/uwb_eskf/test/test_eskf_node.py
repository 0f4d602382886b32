"""The installed eskf_node over DDS: simulated flights played into it by the installed `play`,
its outputs, diagnostics, services and parameters seen from a test probe."""

from __future__ import annotations

import dataclasses
import math
import subprocess

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger
from tf2_msgs.msg import TFMessage

from uwb_bag.reader import project_layout, read_flight
from uwb_common.core.anchors import load_anchors
from uwb_common.core.imu import GRAVITY_M_S2
from uwb_common.simulation.flight import FlightPlan
from uwb_common.testing import executable_path
from uwb_eskf.core.config import EskfConfig
from uwb_eskf.core.estimator import UwbImuEstimator
from uwb_eskf.core.measurements import in_arrival_order
from uwb_eskf.core.runner import MeasurementRunner
from uwb_eskf.offline import load_config
from uwb_eskf.ros.eskf_node import input_qos
from uwb_tdoa_msgs.msg import TdoaInnovation
from uwb_tdoa_msgs.srv import SetPose

PLAN = FlightPlan(duration_s=6.0, hold_s=1.0)
RELIABLE = QoSProfile(depth=10_000, reliability=ReliabilityPolicy.RELIABLE)
UNKNOWN_ANCHOR = 42
PLAY_RATE = 3.0  # bag seconds per second: the tests' flights are short and their IMU 200 Hz


class Probe:
    """What the test sees of the node: odometry, the node's latest diagnostics, its services."""

    def __init__(self, ros_probe) -> None:
        self.ros = ros_probe
        self.odometry: list[Odometry] = []
        self.diagnostics: dict[str, object] = {}
        node = ros_probe.node
        self._odometry = node.create_subscription(Odometry, "/odometry", self.odometry.append, RELIABLE)
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 100)
        self.reset = node.create_client(Trigger, "/reset")
        self.set_pose = node.create_client(SetPose, "/set_pose")

    def _on_diagnostics(self, array: DiagnosticArray) -> None:
        for status in array.status:
            self.diagnostics[status.name.rsplit(": ", 1)[1]] = status

    def status(self, part: str, condition=lambda status: True, timeout_s: float = 10.0):
        """The node's latest report on `part` once `condition` holds for it."""
        self.ros.spin_until(lambda: part in self.diagnostics and condition(self.diagnostics[part]), timeout_s,
                            f"a '{part}' report that satisfies the test")
        return self.diagnostics[part]

    def call(self, client, request, timeout_s: float = 10.0):
        self.ros.spin_until(client.service_is_ready, timeout_s, f"service {client.srv_name}")
        future = client.call_async(request)
        self.ros.spin_until(future.done, timeout_s, f"an answer from {client.srv_name}")
        return future.result()

    def play(self, bag, *arguments: str) -> None:
        """Play `bag` into the node (once the node's odometry reaches this probe and its inputs have
        subscribers) and spin until it is over."""
        self.ros.spin_until(lambda: self._odometry.get_publisher_count() > 0, 10.0, "the node's odometry")
        player = subprocess.Popen([str(executable_path("uwb_bag", "play")), str(bag), "--wait-for", "imu",
                                   "--wait-for", "tdoa", "--rate", str(PLAY_RATE), *arguments],
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.ros.spin_until(lambda: player.poll() is not None, 60.0, "the player to finish")
        self.ros.spin_for(0.5)
        assert player.returncode == 0, player.stdout.read()


@pytest.fixture
def probe(ros_probe):
    return Probe(ros_probe)


@pytest.fixture(scope="module")
def flight_bag(tmp_path_factory, simulate_with, write_project_bag):
    """A simulated flight as a project-profile bag, and the flight."""
    flight = simulate_with(EskfConfig(), 51, plan=PLAN)
    return write_project_bag(tmp_path_factory.mktemp("flight") / "bag", flight), flight


def start_node(launch_node, config_dir, **parameters):
    defaults = {"anchors_file": str(config_dir / "anchors" / "util_0426.yaml"), "expected_imu_rate_hz": 200.0,
                "diagnostics_period_s": 0.2, "qos_overrides": {"/odometry": {"publisher": {"depth": 1000}}}}
    return launch_node("uwb_eskf", "eskf_node", {**defaults, **parameters}, params_files=[config_dir / "eskf.yaml"])


def test_odometry_follows_the_played_flight_with_the_data_stamps(launch_node, probe, flight_bag, config_dir):
    bag, flight = flight_bag
    start_node(launch_node, config_dir)
    probe.play(bag)
    assert len(probe.odometry) > 0.8 * 200 * (PLAN.duration_s - PLAN.hold_s)
    last = probe.odometry[-1]
    stamp = last.header.stamp.sec + last.header.stamp.nanosec * 1e-9
    assert stamp == pytest.approx(flight.imu[-1, 0], abs=1e-6)
    position = np.array([last.pose.pose.position.x, last.pose.pose.position.y, last.pose.pose.position.z])
    assert np.linalg.norm(position - flight.truth_position_m[-1]) < 0.3
    assert (last.header.frame_id, last.child_frame_id) == ("map", "base_link")


LOSSLESS = {"subscription": {"reliability": "reliable", "history": "keep_all"}}


def test_tdoa_delivered_late_is_fused_at_its_stamp_and_the_odometry_does_not_wait(
        launch_node, probe, simulate_with, write_project_bag, tmp_path, config_dir):
    flight = simulate_with(EskfConfig(), 53, plan=PLAN)
    bag = write_project_bag(tmp_path / "late_tdoa", flight, tdoa_delay_s=0.3)
    innovations = []
    probe.ros.node.create_subscription(TdoaInnovation, "/innovations", innovations.append, RELIABLE)
    start_node(launch_node, config_dir, qos_overrides={"/odometry": {"publisher": {"depth": 1000}},
                                                       "/innovations": {"publisher": {"depth": 10000}},
                                                       "/imu": LOSSLESS, "/tdoa": LOSSLESS})
    probe.ros.spin_until(lambda: probe.ros.node.count_publishers("/innovations") > 0, 10.0, "the node's publishers")
    probe.play(bag)
    estimator = UwbImuEstimator(load_config(config_dir / "eskf.yaml"),
                                load_anchors(config_dir / "anchors" / "util_0426.yaml"))
    played = read_flight([bag], project_layout())
    steps = list(MeasurementRunner(estimator, 420.0).run(in_arrival_order(played.imu, played.tdoa)))  # the replay
    tracked = [output.time_s for step in steps for output in step.outputs]
    # The TDOA stamped after the last IMU sample wait for the next one; the rest, the backlog of
    # a node the machine let fall behind included, are fused once the IMU has gone silent.
    replayed = [innovation for step in steps for innovation in step.innovations]
    taken = sum(innovation.time_s <= played.imu[-1, 0] for innovation in replayed)
    probe.ros.spin_until(lambda: len(innovations) >= taken, 30.0, "the updates")
    probe.ros.spin_for(0.5)  # and no more
    assert taken > 100 and len(innovations) == taken
    np.testing.assert_allclose([m.innovation for m in innovations],
                               [i.innovation_m for i in replayed[:len(innovations)]], rtol=0, atol=1e-9)
    # An output for every tracked sample, the last one's included: none waited for the TDOA 0.3 s
    # behind it; the first as soon as the fix that starts tracking arrived, 0.3 s after its stamp
    # (waiting, it would be the fix's own sample), or the samples later that a loaded machine had
    # waiting when the node took the fix (0.57 s of them once on the CI machine, at its start).
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in probe.odometry]
    assert tracked[0] + 0.3 - 0.011 <= stamps[0] <= tracked[0] + 0.3 + 1.0
    np.testing.assert_allclose(stamps, [t for t in tracked if t >= stamps[0] - 1e-9], rtol=0, atol=1e-9)
    assert _value(probe.status("tdoa"), "stale") == "0"


def test_waiting_for_stamp_order_tdoa_delivered_late_gives_the_replays_outputs(
        launch_node, probe, simulate_with, write_project_bag, tmp_path, config_dir):
    flight = simulate_with(EskfConfig(), 52, plan=PLAN)
    bag = write_project_bag(tmp_path / "late_tdoa", flight, tdoa_delay_s=0.3)
    start_node(launch_node, config_dir, wait_for_stamp_order=True,
               qos_overrides={"/odometry": {"publisher": {"depth": 1000}}, "/imu": LOSSLESS, "/tdoa": LOSSLESS})
    probe.play(bag)
    config = load_config(config_dir / "eskf.yaml")
    runner = MeasurementRunner(UwbImuEstimator(config, load_anchors(config_dir / "anchors" / "util_0426.yaml")), 420.0)
    played = read_flight([bag], project_layout())  # the stamps as the node reads them, sec + nanosec
    # In stamp order; the samples after the last TDOA stay held, as in the node: none comes to release them.
    expected = [output for measurement in in_arrival_order(played.imu, played.tdoa)
                for output in runner.add(measurement).outputs]
    probe.ros.spin_until(lambda: len(probe.odometry) >= len(expected), 30.0, "every output")  # a backlog too
    probe.ros.spin_for(0.5)  # and no more
    assert len(expected) > 500
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in probe.odometry]
    np.testing.assert_allclose(stamps, [o.time_s for o in expected], rtol=0, atol=1e-9)
    positions = [(m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z) for m in probe.odometry]
    np.testing.assert_allclose(positions, [o.position_m for o in expected], rtol=0, atol=1e-9)
    assert _value(probe.status("tdoa"), "IMU or TDOA out of stamp order") == "0"


def test_pose_and_innovations_reach_their_subscribers(launch_node, probe, flight_bag, config_dir):
    bag, _ = flight_bag
    poses, innovations = [], []
    probe.ros.node.create_subscription(PoseWithCovarianceStamped, "/pose", poses.append, RELIABLE)
    probe.ros.node.create_subscription(TdoaInnovation, "/innovations", innovations.append, RELIABLE)
    start_node(launch_node, config_dir)
    probe.ros.spin_until(lambda: probe.ros.node.count_publishers("/innovations") > 0, 10.0, "the node's publishers")
    probe.play(bag)
    assert len(poses) > 0.8 * len(probe.odometry) > 0
    last_pose = poses[-1]
    (odometry,) = [m for m in probe.odometry if m.header.stamp == last_pose.header.stamp]
    assert odometry.pose.pose == last_pose.pose.pose
    assert len(innovations) > 100 and all(0.0 <= m.weight <= 1.0 for m in innovations)


def test_nan_imu_samples_and_unknown_anchors_are_counted_and_reported_not_fatal(
        launch_node, probe, flight_bag, config_dir, write_project_bag, tmp_path):
    _, flight = flight_bag
    imu, tdoa = flight.imu.copy(), flight.tdoa.copy()
    imu[1000:1005, 1] = math.nan  # at 5 s: tracking by then
    tdoa[::10, 2] = UNKNOWN_ANCHOR
    start_node(launch_node, config_dir)
    probe.play(write_project_bag(tmp_path / "bad", dataclasses.replace(flight, imu=imu, tdoa=tdoa)))
    imu_status = probe.status("imu", lambda s: _value(s, "non-finite samples") == "5")
    tdoa_status = probe.status("tdoa", lambda s: _value(s, f"unknown anchor {UNKNOWN_ANCHOR}") is not None)
    assert int(_value(tdoa_status, f"unknown anchor {UNKNOWN_ANCHOR}")) == len(tdoa[::10])
    assert imu_status.values  # the node still reports, and it kept tracking:
    assert probe.status("estimator").message == "tracking"
    late = [m for m in probe.odometry if m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 > imu[1010, 0]]
    assert late


def test_a_node_started_before_any_anchors_waits_for_the_anchors_topic(launch_node, probe, flight_bag, config_dir):
    bag, _ = flight_bag
    start_node(launch_node, config_dir, anchors_file="")
    waiting = probe.status("estimator")
    assert waiting.message == "not started: no anchors yet: waiting for the latched `anchors` topic"
    assert probe.call(probe.reset, Trigger.Request()).success is False
    launch_node("uwb_common", "anchor_publisher", {"anchors_file": str(config_dir / "anchors" / "util_0426.yaml")})
    probe.status("estimator", lambda s: not s.message.startswith("not started"))
    probe.play(bag)
    assert probe.odometry


def test_set_pose_starts_tracking_at_the_given_pose_without_a_fix(launch_node, probe, flight_bag, config_dir):
    bag, flight = flight_bag
    start_node(launch_node, config_dir, fix_min_pairs=EskfConfig.__dataclass_fields__["fix_min_pairs"].metadata[
        "high"])  # no fix can ever pass
    request = SetPose.Request()
    request.pose.header.frame_id = "map"
    request.pose.pose.pose.position.x, request.pose.pose.pose.position.y = 0.0, 0.0
    request.pose.pose.pose.position.z = float(flight.truth_position_m[0, 2])
    response = probe.call(probe.set_pose, request)
    assert response.success, response.message
    probe.play(bag, "--duration", "1.0")
    assert probe.odometry
    first = probe.odometry[0].pose.pose.position
    assert np.hypot(first.x, first.y) < 0.05


@pytest.mark.parametrize(("frame", "quaternion_w", "reason"), [
    ("odom", 1.0, "must be in map_frame 'map', got 'odom'"),
    ("map", 0.0, "non-zero quaternion"),
])
def test_set_pose_refuses_an_unusable_pose_with_the_reason(launch_node, probe, config_dir, frame, quaternion_w,
                                                           reason):
    start_node(launch_node, config_dir)
    request = SetPose.Request()
    request.pose.header.frame_id = frame
    request.pose.pose.pose.orientation.w = quaternion_w
    response = probe.call(probe.set_pose, request)
    assert not response.success and reason in response.message


def test_reset_restarts_the_estimator_from_levelling(launch_node, probe, flight_bag, config_dir):
    bag, _ = flight_bag
    start_node(launch_node, config_dir)
    probe.play(bag)
    response = probe.call(probe.reset, Trigger.Request())
    assert response.success, response.message
    status = probe.status("estimator", lambda s: _value(s, "phase") == "levelling")
    assert _value(status, "last recovery cause") == "reset service called"


def test_a_looping_bag_restarts_the_estimator_instead_of_corrupting_it(launch_node, probe, flight_bag, config_dir):
    bag, flight = flight_bag
    node = start_node(launch_node, config_dir)
    player = subprocess.Popen([str(executable_path("uwb_bag", "play")), str(bag), "--loop", "--wait-for", "imu",
                               "--wait-for", "tdoa", "--rate", str(PLAY_RATE)], stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True)
    try:
        probe.ros.spin_until(lambda: _after_the_jump(probe.odometry)[-1:].sum() > flight.imu[-1, 0] - 0.05, 30.0,
                             "odometry to the end of the second lap")
    finally:
        player.terminate()
        player.wait(timeout=10)
    assert int(_value(probe.status("imu"), "time jumps")) >= 1  # one per lap played
    node.wait_for_output("IMU time jump of -", timeout_s=5.0)
    assert "estimator reset" in node.output()
    second_lap = _after_the_jump(probe.odometry)
    assert second_lap.size > 0.8 * 200 * (PLAN.duration_s - PLAN.hold_s) and np.all(np.diff(second_lap) > 0)


def _after_the_jump(odometry: list[Odometry]) -> np.ndarray:
    """The stamps after the one backwards step of a looped bag (empty before it)."""
    stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in odometry])
    backwards = np.flatnonzero(np.diff(stamps) < 0)
    return stamps[backwards[0] + 1:] if backwards.size else np.array([])


def test_imu_in_g_and_degrees_per_second_is_read_through_the_unit_parameters(
        launch_node, probe, flight_bag, config_dir, write_project_bag, tmp_path):
    _, flight = flight_bag
    imu = flight.imu.copy()
    imu[:, 1:4] /= GRAVITY_M_S2
    imu[:, 4:7] = np.degrees(imu[:, 4:7])
    start_node(launch_node, config_dir, imu_accel_unit="g", imu_gyro_unit="deg/s")
    probe.play(write_project_bag(tmp_path / "util_units", dataclasses.replace(flight, imu=imu)))
    last = probe.odometry[-1].pose.pose.position
    assert np.linalg.norm(np.array([last.x, last.y, last.z]) - flight.truth_position_m[-1]) < 0.3


def test_publish_tf_puts_each_odometrys_pose_on_tf(launch_node, probe, flight_bag, config_dir):
    bag, _ = flight_bag
    transforms = []
    probe.ros.node.create_subscription(TFMessage, "/tf", lambda m: transforms.extend(m.transforms), RELIABLE)
    start_node(launch_node, config_dir, publish_tf=True)
    probe.ros.spin_until(lambda: probe.ros.node.count_publishers("/tf") > 0, 10.0, "the node's /tf")
    probe.play(bag)
    odometry_at = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in probe.odometry}
    assert len(transforms) > 0.9 * len(probe.odometry) > 100  # /tf keeps the last 100, as tf2_ros does
    for transform in transforms:
        odometry = odometry_at[transform.header.stamp.sec, transform.header.stamp.nanosec]
        assert (transform.header.frame_id, transform.child_frame_id) == ("map", "base_link")
        position, orientation = odometry.pose.pose.position, odometry.pose.pose.orientation
        assert (transform.transform.translation.x, transform.transform.translation.y,
                transform.transform.translation.z) == (position.x, position.y, position.z)
        assert transform.transform.rotation == orientation


@pytest.mark.parametrize(("parameter", "value", "message"), [
    ("tdoa_std_m", 0.0, "parameter 'tdoa_std_m' = 0.0: must be > 0"),
    ("tdoa_std_m", 11.0, "parameter 'tdoa_std_m': Invalid parameter value (11.0)"),
    ("imu_accel_unit", "mg", "parameter 'imu_accel_unit' = 'mg': choose one of g, m/s^2"),
    ("baud_rate", 115200, "unknown parameter(s) baud_rate for node 'eskf_node'"),
    ("imu_max_gap_s", 0.001, "'imu_max_gap_s' must exceed 'imu_gap_s'"),
])
def test_a_bad_parameter_exits_2_with_one_line_naming_it(launch_node, config_dir, parameter, value, message):
    node = start_node(launch_node, config_dir, **{parameter: value})
    assert node.wait(timeout_s=15.0) == 2
    output = node.output()
    assert message in output
    assert "Traceback" not in output


@pytest.mark.parametrize("history_length_s", [0.0, 1.0, 60.0])
def test_an_input_queue_holds_seconds_of_input_beyond_a_short_history(history_length_s):
    """A node starved of CPU for a few seconds (a loaded handheld, five agents on two cores)
    still takes every sample: it falls behind and catches up, rather than seeing an IMU gap.
    Twice the 1.5 s that five agents' filters fell behind by on two cores, at least."""
    rate_hz = 200.0
    assert input_qos(rate_hz, history_length_s).depth >= rate_hz * max(history_length_s, 3.0)


def _value(status, key: str):
    return next((value.value for value in status.values if value.key == key), None)
