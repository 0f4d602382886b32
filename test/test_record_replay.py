"""A flight played over DDS and recorded (`play` → `record`, the installed commands) replays as
its source does: the same estimate at every stamp (`replay`, offline)."""

from __future__ import annotations

import json
import pathlib
import subprocess

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer

from uwb_bag.testing import played_records
from uwb_bag.typestore import project_typestore
from uwb_common.testing import executable_path

FLIGHT = "0426-traj1.bag"
PLAYED_S = 4.0  # of the flight: the filter starts at 2.2 s, so the replays have estimates to compare
TOPIC_TYPES = {"/tdoa": "uwb_tdoa_msgs/msg/Tdoa", "/imu": "sensor_msgs/msg/Imu",
               "/truth": "geometry_msgs/msg/PoseWithCovarianceStamped"}


def write_bag(path: pathlib.Path, records: list[tuple[int, str, bytes]]) -> None:
    """(log time ns, topic, CDR) records as a ROS 2 bag of the project's topics."""
    typestore = project_typestore()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {topic: writer.add_connection(topic, msgtype, typestore=typestore)
                       for topic, msgtype in TOPIC_TYPES.items()}
        for log_time_ns, topic, data in records:
            writer.write(connections[topic], log_time_ns, data)


def replayed(bag: pathlib.Path, output: pathlib.Path, util_data_dir: pathlib.Path) -> tuple[dict, np.ndarray]:
    """The replay report of a project-profile bag and its estimate's (stamp, x, y, z) rows."""
    result = subprocess.run([str(executable_path("uwb_eskf", "replay")), str(bag), "--anchors",
                             str(util_data_dir / "anchors_0426.yaml"), "--truth-topic", "/truth", "--output",
                             str(output / "estimate"), "--report", str(output / "report.json")],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr
    with AnyReader([output / "estimate"], default_typestore=project_typestore()) as reader:
        connections = [connection for connection in reader.connections if connection.topic == "/eskf/odometry"]
        rows = []
        for connection, _, raw in reader.messages(connections=connections):
            odometry = reader.deserialize(raw, connection.msgtype)
            position = odometry.pose.pose.position
            rows.append((odometry.header.stamp.sec + odometry.header.stamp.nanosec * 1e-9,
                         position.x, position.y, position.z))
    return json.loads((output / "report.json").read_text()), np.array(rows)


def test_a_played_and_recorded_flight_replays_as_its_source(launch_node, tmp_path, util_data_dir):
    records = played_records([util_data_dir / FLIGHT], "util", PLAYED_S)
    recording = tmp_path / "recorded"
    # --count ends the recording exactly when the last message is in; a lost one runs into --duration.
    recorder = launch_node("uwb_bag", "record", arguments=[str(recording), *(topic[1:] for topic in TOPIC_TYPES),
                                                            "--qos", "reliable", "--count", str(len(records)),
                                                            "--duration", "40"])
    player = launch_node("uwb_bag", "play", arguments=[
        str(util_data_dir / FLIGHT), "--profile", "util", "--duration", str(PLAYED_S),
        *[argument for topic in TOPIC_TYPES for argument in ("--wait-for", topic[1:])]])
    assert player.wait(timeout_s=60) == 0, player.output()
    assert recorder.wait(timeout_s=60) == 0, recorder.output()
    source = tmp_path / "source"  # the played window at its own log times
    write_bag(source, records)

    report_recorded, estimate_recorded = replayed(recording, tmp_path / "replay_recorded", util_data_dir)
    report_source, estimate_source = replayed(source, tmp_path / "replay_source", util_data_dir)
    for key in ("n_imu", "n_tdoa", "n_tdoa_accepted", "n_tdoa_rejected", "n_estimates", "initialised_at_s",
                "rmse_m", "recovery_events"):
        assert report_recorded[key] == report_source[key], key
    assert len(estimate_recorded) > 50
    assert np.array_equal(estimate_recorded, estimate_source)
