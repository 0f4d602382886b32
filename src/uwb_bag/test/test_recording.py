"""The recorder's ROS-free part: the bag it writes, what it refuses, how it subscribes."""

import json
import pathlib

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosbags.interfaces import QosDurability, QosReliability, QosTime

from uwb_bag.playback import BagPlayback
from uwb_bag.recording import (
    RECORDING_METADATA,
    NothingRecorded,
    RecordedTopic,
    RecordingError,
    bag_recording,
    check_new_output,
    offered_qos,
    subscription_policy,
    summary_line,
    typestore_for,
)
from uwb_bag.typestore import TDOA_TYPE, project_typestore
from uwb_common.ros.paths import resolve_path

INFINITE_NS = 2 ** 63 - 1  # rmw's infinite duration
IMU_TYPE, ANCHORS_TYPE = "sensor_msgs/msg/Imu", "uwb_tdoa_msgs/msg/AnchorArray"
RMW_RELIABLE, RMW_BEST_EFFORT, RMW_TRANSIENT_LOCAL, RMW_VOLATILE = 1, 2, 1, 2


def publisher_qos(reliability: int = RMW_RELIABLE, durability: int = RMW_VOLATILE):
    """A publisher's offered profile as the graph reports it (history unknown, depth 0)."""
    return offered_qos(3, 0, reliability, durability, INFINITE_NS, INFINITE_NS, 1, INFINITE_NS, False)


def cdr_messages(typestore):
    """Three Imu and two Tdoa messages as CDR, with distinct contents."""
    types = typestore.types
    imu = [typestore.serialize_cdr(types[IMU_TYPE](
        header=types["std_msgs/msg/Header"](stamp=types["builtin_interfaces/msg/Time"](sec=k, nanosec=0),
                                            frame_id="imu"),
        orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=np.zeros(9),
        angular_velocity=types["geometry_msgs/msg/Vector3"](x=0.1 * k, y=0.0, z=0.0),
        angular_velocity_covariance=np.zeros(9),
        linear_acceleration=types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=9.8 + k),
        linear_acceleration_covariance=np.zeros(9)), IMU_TYPE) for k in range(3)]
    tdoa = [typestore.serialize_cdr(types[TDOA_TYPE](
        header=types["std_msgs/msg/Header"](stamp=types["builtin_interfaces/msg/Time"](sec=k, nanosec=5),
                                            frame_id="tag"),
        anchor_a=k, anchor_b=k + 1, distance_diff=0.5 * k, variance=0.0), TDOA_TYPE) for k in range(2)]
    return imu, tdoa


TOPICS = [RecordedTopic("/imu", IMU_TYPE, (publisher_qos(RMW_BEST_EFFORT),)),
          RecordedTopic("/tdoa", TDOA_TYPE, (publisher_qos(),))]


def test_the_bag_holds_each_message_as_given_at_its_log_time_and_appears_whole(tmp_path):
    typestore = typestore_for([IMU_TYPE, TDOA_TYPE])
    imu, tdoa = cdr_messages(typestore)
    arrivals = [(1_000, 0, imu[0]), (1_500, 1, tdoa[0]), (2_000, 0, imu[1]), (2_100, 1, tdoa[1]), (3_000, 0, imu[2])]
    output = tmp_path / "flight"
    with bag_recording(output, TOPICS, typestore) as recorder:
        for log_time_ns, index, data in arrivals:
            recorder.write(index, log_time_ns, data)
        assert not output.exists()  # written beside it until closed
        recorder.metadata["stopped_by"] = "SIGINT"
    assert recorder.counts == [3, 2]
    assert sorted(path.name for path in tmp_path.iterdir()) == ["flight"]  # no temporary left
    assert sorted(path.name for path in output.iterdir()) == ["flight.mcap", "metadata.yaml"]
    with AnyReader([output]) as reader:
        read = [(log_time_ns, connection.topic, bytes(raw)) for connection, log_time_ns, raw in reader.messages()]
        qos = {connection.topic: connection.ext.offered_qos_profiles for connection in reader.connections}
        assert {connection.topic: connection.msgtype for connection in reader.connections} == {
            "/imu": IMU_TYPE, "/tdoa": TDOA_TYPE}
    assert read == [(log_time_ns, TOPICS[index].name, data) for log_time_ns, index, data in arrivals]
    assert qos["/imu"][0].reliability == QosReliability.BEST_EFFORT
    assert qos["/tdoa"][0].reliability == QosReliability.RELIABLE
    with (output / "flight.mcap").open("rb") as file:
        metadata = {record.name: record.metadata for record in make_reader(file).iter_metadata()}
    assert metadata[RECORDING_METADATA] == {"stopped_by": "SIGINT"}


def test_play_reads_the_recorded_bag_back_in_log_time_order(tmp_path):
    typestore = typestore_for([IMU_TYPE, TDOA_TYPE])
    imu, tdoa = cdr_messages(typestore)
    with bag_recording(tmp_path / "bag", TOPICS, typestore) as recorder:
        recorder.write(0, 10, imu[0])
        recorder.write(1, 20, tdoa[0])
    playback = BagPlayback([tmp_path / "bag"])
    try:
        played = [(log_time_ns, playback.topics[index].name, data) for log_time_ns, index, data in playback.messages()]
    finally:
        playback.close()
    assert played == [(10, "/imu", imu[0]), (20, "/tdoa", tdoa[0])]
    assert playback.damage is None


def test_max_messages_keeps_the_first_n_of_all_topics_together(tmp_path):
    typestore = typestore_for([IMU_TYPE, TDOA_TYPE])
    imu, tdoa = cdr_messages(typestore)
    full_before_each = []
    with bag_recording(tmp_path / "bag", TOPICS, typestore, max_messages=3) as recorder:
        for log_time_ns, (index, data) in enumerate([(0, imu[0]), (1, tdoa[0]), (0, imu[1]), (1, tdoa[1])]):
            full_before_each.append(recorder.full)
            recorder.write(index, log_time_ns, data)  # the fourth is one too many
    assert full_before_each == [False, False, False, True]
    assert recorder.counts == [2, 1]
    with AnyReader([tmp_path / "bag"]) as reader:
        assert reader.message_count == 3


def test_a_recording_without_messages_keeps_no_bag(tmp_path):
    with pytest.raises(NothingRecorded), bag_recording(tmp_path / "bag", TOPICS, typestore_for([IMU_TYPE])):
        pass
    assert list(tmp_path.iterdir()) == []


def test_an_error_while_recording_keeps_nothing(tmp_path):
    typestore = typestore_for([IMU_TYPE, TDOA_TYPE])
    imu, _ = cdr_messages(typestore)
    with pytest.raises(OSError, match="disk full"), bag_recording(tmp_path / "bag", TOPICS, typestore) as recorder:
        recorder.write(0, 1, imu[0])
        raise OSError("disk full")
    assert list(tmp_path.iterdir()) == []


def test_an_existing_output_or_a_file_in_its_path_is_refused(tmp_path):
    (tmp_path / "taken").mkdir()
    with pytest.raises(RecordingError, match=r"output .*taken exists; choose a new directory"):
        check_new_output(tmp_path / "taken")
    (tmp_path / "plain_file").write_text("x")
    with pytest.raises(RecordingError, match=r"plain_file is not a directory"):
        check_new_output(tmp_path / "plain_file" / "bag")
    check_new_output(tmp_path / "new" / "bag")  # a missing parent is made when the bag is written


def test_a_type_outside_the_project_typestore_gets_its_installed_definition_and_ros_hash():
    assert ANCHORS_TYPE not in project_typestore().fielddefs
    typestore = typestore_for([ANCHORS_TYPE])
    assert "uwb_tdoa_msgs/msg/Anchor" in typestore.fielddefs  # the element type, loaded with it
    description = json.loads(resolve_path("package://uwb_tdoa_msgs/msg/AnchorArray.json").read_text())
    ros_hash = next(entry["hash_string"] for entry in description["type_hashes"]
                    if entry["type_name"] == ANCHORS_TYPE)
    assert typestore.hash_rihs01(ANCHORS_TYPE) == ros_hash


@pytest.mark.parametrize(("msgtype", "message"), [
    ("nosuch_msgs/msg/Thing", "no definition of nosuch_msgs/msg/Thing is installed"),
    ("uwb_tdoa_msgs/msg/NoSuchThing", "no definition of uwb_tdoa_msgs/msg/NoSuchThing is installed"),
    ("uwb_tdoa_msgs/srv/SetPose", "not a message type"),
])
def test_a_type_without_an_installed_definition_is_named(msgtype, message):
    with pytest.raises(RecordingError, match=message):
        typestore_for([msgtype])


@pytest.mark.parametrize(("mode", "offered", "reliable", "transient_local", "unheard"), [
    ("auto", [(RMW_BEST_EFFORT, RMW_VOLATILE)], False, False, 0),  # a sensor-data publisher
    ("auto", [(RMW_RELIABLE, RMW_TRANSIENT_LOCAL)], True, True, 0),  # a latched one
    ("auto", [(RMW_RELIABLE, RMW_TRANSIENT_LOCAL), (RMW_BEST_EFFORT, RMW_VOLATILE)], False, False, 0),
    ("auto", [(RMW_RELIABLE, RMW_VOLATILE)], True, False, 0),
    ("sensor", [(RMW_RELIABLE, RMW_TRANSIENT_LOCAL)], False, False, 0),
    ("reliable", [(RMW_BEST_EFFORT, RMW_VOLATILE), (RMW_RELIABLE, RMW_VOLATILE)], True, False, 1),
])
def test_the_subscription_matches_what_the_publishers_offer(mode, offered, reliable, transient_local, unheard):
    policy = subscription_policy(mode, [publisher_qos(*profile) for profile in offered])
    assert (policy.reliable, policy.transient_local, policy.unheard_publishers) == (reliable, transient_local,
                                                                                    unheard)


def test_offered_qos_keeps_rmw_values_and_rosbag2s_infinite_duration():
    qos = offered_qos(1, 7, RMW_RELIABLE, RMW_TRANSIENT_LOCAL, 1_500_000_000, INFINITE_NS, 1, INFINITE_NS, False)
    assert (qos.depth, qos.reliability, qos.durability) == (7, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL)
    assert qos.deadline == QosTime(1, 500_000_000)
    # What rosbag2 writes for RMW_DURATION_INFINITE, so `ros2 bag play` reads it back as infinite.
    assert qos.lifespan == QosTime(9223372036, 854775807)


def test_summary_names_every_topic_with_its_count():
    line = summary_line(pathlib.Path("out/bag"), TOPICS, [3, 0], 2.04, "SIGINT")
    assert line == "3 messages in 2.0 s into out/bag (/imu 3, /tdoa 0); stopped by SIGINT"
