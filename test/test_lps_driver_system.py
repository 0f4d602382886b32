"""System tests: lps_emulator -> pty -> installed lps_driver_node -> DDS -> test probe."""

from __future__ import annotations

import bisect
import json
import math
import signal
import subprocess
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from rclpy.qos import qos_profile_sensor_data

from lps_driver.core.tdoa_engine import Rejection
from uwb_common.core.anchors import load_anchors
from uwb_common.ros.qos import LATCHED
from uwb_common.testing import executable_path
from uwb_tdoa_msgs.msg import AnchorArray, Tdoa

STAMP_MATCH_S = 0.005  # packets of one anchor are ≥ 15 ms apart: the nearest within 5 ms is the one


class Emulator:
    """The installed lps_emulator in its own process, its truth file read on demand."""

    def __init__(self, tmp_path, config_dir, *arguments: str) -> None:
        self.link = tmp_path / "ttyLPS"
        self.truth_path = tmp_path / "truth.jsonl"
        command = [str(executable_path("lps_driver", "lps_emulator")), "--link", str(self.link),
                   "--anchors", str(config_dir / "anchors" / "util_0426.yaml"), "--truth", str(self.truth_path),
                   *arguments]
        self.process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        ready = self.process.stdout.readline()
        assert ready.startswith("ready"), f"lps_emulator did not start: {ready}{self.process.stdout.read()}"

    def replug(self) -> None:
        self.process.send_signal(signal.SIGUSR1)

    def stop(self) -> None:
        self.process.terminate()
        self.process.wait(timeout=10)

    def truth(self, covering_s: float = 0.0, timeout_s: float = 10.0):
        """Scenario and, per anchor, the sorted host times of its receptions with the tag positions.

        Waits until the truth reaches host time `covering_s`: the emulator writes a reception's
        line just after the frame, so a busy machine may show the driver's TDOA first.
        """
        deadline = time.monotonic() + timeout_s
        while True:
            lines = [json.loads(line) for line in self.truth_path.read_text().splitlines() if line.endswith("}")]
            if lines[-1].get("host_time_s", 0.0) >= covering_s or time.monotonic() > deadline:
                break
            time.sleep(0.05)
        scenario, receptions = lines[0], {}
        for line in lines[1:]:
            receptions.setdefault(line["anchor"], []).append((line["host_time_s"], line["position_m"]))
        return scenario, receptions


@pytest.fixture
def start_emulator(tmp_path, config_dir):
    emulators = []

    def start(*arguments: str) -> Emulator:
        emulators.append(Emulator(tmp_path, config_dir, *arguments))
        return emulators[-1]

    yield start
    for emulator in emulators:
        emulator.stop()


def start_driver(launch_node, config_dir, emulator: Emulator, **parameters):
    # The shipped config with the emulator's port and no I2C bus (there is none here).
    overrides = {"port": str(emulator.link), "imu_source": "none", **parameters}
    return launch_node("lps_driver", "lps_driver_node", params_files=[config_dir / "lps_driver.yaml"],
                       ros_arguments=[arg for key, value in overrides.items() for arg in ("-p", f"{key}:={value}")])


def stamp_s(message) -> float:
    return message.header.stamp.sec + message.header.stamp.nanosec * 1e-9


def errors_against_truth(messages, emulator: Emulator):
    """(distance-difference error m, stamp error s) of each TDOA against the reception it stamps."""
    scenario, receptions = emulator.truth(covering_s=max(stamp_s(message) for message in messages))
    anchors = {int(key): value for key, value in scenario["anchors"].items()}
    results = []
    for message in messages:
        times = [t for t, _ in receptions[message.anchor_b]]
        index = min((i for i in (bisect.bisect(times, stamp_s(message)) - 1, bisect.bisect(times, stamp_s(message)))
                     if 0 <= i < len(times)), key=lambda i: abs(times[i] - stamp_s(message)))
        true_time_s, position = receptions[message.anchor_b][index]
        assert abs(true_time_s - stamp_s(message)) < STAMP_MATCH_S, "a TDOA stamped far from any reception"
        truth = math.dist(position, anchors[message.anchor_b]) - math.dist(position, anchors[message.anchor_a])
        results.append((message.distance_diff - truth, stamp_s(message) - true_time_s))
    return results


@pytest.mark.parametrize("protocol", ["tdoa2", "tdoa3"])
def test_published_tdoa_match_emulator_truth_within_1_cm_with_drifting_clocks(
        protocol, start_emulator, launch_node, ros_probe, config_dir):
    # Anchor clocks within ±30 ppm drifting by up to 0.1 ppm/s, the sniffer at +15 ppm; boot
    # text, garbage and cut frames too.
    emulator = start_emulator("--protocol", protocol, "--anchor-ppm", "30", "--anchor-drift-ppm-per-s", "0.1",
                              "--sniffer-ppm", "15",
                              "--garbage-probability", "0.01", "--cut-probability", "0.01", "--seed", "7")
    start_driver(launch_node, config_dir, emulator)
    messages = ros_probe.collect(Tdoa, "tdoa", qos_profile_sensor_data, count=800, timeout_s=30)
    results = errors_against_truth(messages[100:], emulator)  # after the host-clock fit has settled
    rms_m = math.sqrt(sum(error**2 for error, _ in results) / len(results))
    print(f"{protocol}: {len(results)} TDOA, RMS {rms_m * 1000:.2f} mm against truth")
    assert rms_m <= 0.01
    assert all(message.header.frame_id == "uwb_tag" for message in messages)


def test_stamps_give_the_arrival_time_not_the_read_time(start_emulator, launch_node, ros_probe, config_dir):
    emulator = start_emulator("--protocol", "tdoa2")
    start_driver(launch_node, config_dir, emulator)
    messages = ros_probe.collect(Tdoa, "tdoa", qos_profile_sensor_data, count=600, timeout_s=30)
    stamp_errors_s = sorted(error for _, error in errors_against_truth(messages[100:], emulator))
    assert abs(stamp_errors_s[len(stamp_errors_s) // 2]) < 0.002  # median within 2 ms of the arrival


def test_anchor_positions_announced_on_air_are_published_latched(start_emulator, launch_node, ros_probe, config_dir):
    emulator = start_emulator("--protocol", "tdoa3")
    start_driver(launch_node, config_dir, emulator, publish_anchor_positions="true")
    scenario, _ = emulator.truth()
    expected = {int(key): value for key, value in scenario["anchors"].items()}
    arrays = []
    subscription = ros_probe.node.create_subscription(AnchorArray, "anchors", arrays.append, LATCHED)
    ros_probe.spin_until(lambda: arrays and len(arrays[-1].anchors) == len(expected), 15, "all 8 anchor positions")
    ros_probe.node.destroy_subscription(subscription)
    array = arrays[-1]
    assert array.header.frame_id == "map"
    for anchor in array.anchors:  # float32 on air
        assert math.dist((anchor.position.x, anchor.position.y, anchor.position.z), expected[anchor.id]) < 1e-5


def diagnostics_status(ros_probe, name: str, condition, timeout_s: float):
    """The first /diagnostics status called `name` for which `condition(status)` holds."""
    found = []

    def on_array(array):
        found.extend(status for status in array.status if status.name == name and condition(status))

    subscription = ros_probe.node.create_subscription(DiagnosticArray, "/diagnostics", on_array, 10)
    try:
        ros_probe.spin_until(lambda: found, timeout_s, f"diagnostics '{name}'")
    finally:
        ros_probe.node.destroy_subscription(subscription)
    return found[0]


def values_of(status) -> dict[str, str]:
    return {value.key: value.value for value in status.values}


def test_with_surveyed_anchors_corrupted_frames_give_no_impossible_tdoa_and_are_counted(
        start_emulator, launch_node, ros_probe, config_dir):
    # One byte overwritten in 20% of the frames: the framing has no checksum, and without the
    # survey a corrupted time of flight gives TDOA over 100 m off (seen with this seed).
    emulator = start_emulator("--protocol", "tdoa2", "--corrupt-probability", "0.2", "--seed", "3")
    anchors_path = config_dir / "anchors" / "util_0426.yaml"
    start_driver(launch_node, config_dir, emulator, anchors_file=str(anchors_path))
    messages = ros_probe.collect(Tdoa, "tdoa", qos_profile_sensor_data, count=3000, timeout_s=60)
    anchors = load_anchors(anchors_path)
    excess_m = max(abs(message.distance_diff) - math.dist(anchors.position_m(message.anchor_a),
                                                          anchors.position_m(message.anchor_b))
                   for message in messages)
    assert excess_m <= 0.2
    caught = (f"rejected: {Rejection.TOF_DISAGREES}", f"rejected: {Rejection.BEYOND_BASELINE}")
    status = diagnostics_status(ros_probe, "/lps_driver_node: sniffer",
                                lambda s: sum(int(values_of(s)[key]) for key in caught) > 0, timeout_s=10)
    assert status.level == DiagnosticStatus.OK


def test_driver_survives_unplug_and_replug_and_diagnostics_report_it(
        start_emulator, launch_node, ros_probe, config_dir):
    emulator = start_emulator("--protocol", "tdoa3")
    start_driver(launch_node, config_dir, emulator)
    ros_probe.collect(Tdoa, "tdoa", qos_profile_sensor_data, count=50, timeout_s=20)
    emulator.replug()
    status = diagnostics_status(ros_probe, "/lps_driver_node: serial link",
                                lambda s: values_of(s)["disconnects"] == "1" and values_of(s)["connected"] == "True",
                                timeout_s=15)
    assert status.message == "connected again after 1 disconnect(s)"
    assert values_of(status)["connects"] == "2"
    ros_probe.collect(Tdoa, "tdoa", qos_profile_sensor_data, count=50, timeout_s=20)  # streaming again


def test_managed_node_opens_the_port_when_configured_and_streams_only_when_active(
        start_emulator, launch_node, ros_probe, config_dir):
    emulator = start_emulator("--protocol", "tdoa2")
    driver = start_driver(launch_node, config_dir, emulator, autostart="false")
    client = ros_probe.node.create_client(ChangeState, "/lps_driver_node/change_state")
    assert client.wait_for_service(timeout_sec=15)

    def transition(transition_id: int) -> bool:
        future = client.call_async(ChangeState.Request(transition=Transition(id=transition_id)))
        ros_probe.spin_until(future.done, 10, "change_state")
        return future.result().success

    received = []
    ros_probe.node.create_subscription(Tdoa, "tdoa", received.append, qos_profile_sensor_data)
    assert transition(Transition.TRANSITION_CONFIGURE)
    driver.wait_for_output("opened")
    ros_probe.spin_for(1.0)
    assert received == []
    assert transition(Transition.TRANSITION_ACTIVATE)
    ros_probe.spin_until(lambda: len(received) >= 20, 15, "TDOA once active")


def test_missing_i2c_bus_exits_with_a_message(launch_node, tmp_path, config_dir):
    node = launch_node("lps_driver", "lps_driver_node", params_files=[config_dir / "lps_driver.yaml"],
                       ros_arguments=["-p", f"port:={tmp_path / 'none'}", "-p", "i2c_bus:=231"])
    assert node.wait(timeout_s=15) == 2
    assert "IMU (imu_source lsm9ds1, I2C bus 231)" in node.output()

