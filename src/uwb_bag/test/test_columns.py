"""Fields read in bulk from serialised messages equal what rosbags deserialises, field by field, and
messages serialised in bulk are the bytes rosbags serialises:
ROS 1 (the real UTIL flights) and CDR (every string length, so every alignment); layouts it
cannot read are left to rosbags."""

from operator import attrgetter

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from uwb_bag.columns import bulk_columns, bulk_serialised
from uwb_bag.reader import read_topic_rows
from uwb_bag.typestore import TDOA_TYPE, project_typestore

IMU_FIELDS = ("header.stamp.sec", "header.stamp.nanosec", "linear_acceleration.x", "linear_acceleration.z",
              "angular_velocity.y", "orientation.w")
TDOA_FIELDS = ("header.stamp.sec", "header.stamp.nanosec", "anchor_a", "anchor_b", "distance_diff", "variance")


def deserialised_columns(messages, fields) -> dict[str, np.ndarray]:
    return {field: np.array([attrgetter(field)(message) for message in messages], dtype=float) for field in fields}


def assert_same_columns(bulk, expected) -> None:
    assert bulk is not None
    for field, column in expected.items():
        assert np.array_equal(bulk[field], column), field


def test_every_field_of_the_real_ros1_flights_reads_as_rosbags_deserialises_it(util_data_dir):
    fields = {"/imu_data": IMU_FIELDS, "/tdoa_data": ("header.stamp.sec", "header.stamp.nanosec", "idA", "idB", "data"),
              "/pose_data": ("header.stamp.nanosec", "pose.pose.position.x", "pose.pose.orientation.w")}
    with AnyReader([util_data_dir / "0426-traj9.bag"], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for connection in reader.connections:
            raws = [bytes(raw) for _, _, raw in reader.messages(connections=[connection])]
            messages = [reader.deserialize(raw, connection.msgtype) for raw in raws]
            bulk = bulk_columns(raws, reader.typestore.fielddefs, connection.msgtype, fields[connection.topic],
                                cdr=False)
            assert_same_columns(bulk, deserialised_columns(messages, fields[connection.topic]))


def tdoa_message(typestore, frame_id: str, k: int):
    types = typestore.types
    header = types["std_msgs/msg/Header"](stamp=types["builtin_interfaces/msg/Time"](sec=k, nanosec=7 * k + 1),
                                          frame_id=frame_id)
    return types[TDOA_TYPE](header=header, anchor_a=k % 8, anchor_b=(k + 3) % 8, distance_diff=0.1 * k - 1.0,
                            variance=0.001 * k)


def test_cdr_messages_of_every_frame_id_length_read_as_rosbags_deserialises_them():
    typestore = project_typestore()
    # Frame ids of 0 to 17 characters shift the 8-byte fields through every alignment.
    messages = [tdoa_message(typestore, "f" * (k % 18), k) for k in range(90)]
    raws = [bytes(typestore.serialize_cdr(message, TDOA_TYPE)) for message in messages]
    bulk = bulk_columns(raws, typestore.fielddefs, TDOA_TYPE, TDOA_FIELDS, cdr=True)
    assert_same_columns(bulk, deserialised_columns(messages, TDOA_FIELDS))


def test_big_endian_cdr_is_left_to_rosbags():
    typestore = project_typestore()
    raw = bytearray(typestore.serialize_cdr(tdoa_message(typestore, "uwb", 1), TDOA_TYPE))
    raw[1] = 0x00  # encapsulation kind: big-endian CDR
    assert bulk_columns([bytes(raw)], typestore.fielddefs, TDOA_TYPE, TDOA_FIELDS, cdr=True) is None


def test_a_type_with_a_sequence_is_left_to_rosbags():
    typestore = get_typestore(Stores.ROS2_JAZZY)
    definition = "std_msgs/Header header\nfloat64[] ranges\nfloat64 distance_diff\n"
    typestore.register(get_types_from_msg(definition, TDOA_TYPE))
    assert bulk_columns([bytes(64)], typestore.fielddefs, TDOA_TYPE, ("distance_diff",), cdr=True) is None


def test_a_field_the_type_lacks_is_a_key_error():
    typestore = project_typestore()
    raw = bytes(typestore.serialize_cdr(tdoa_message(typestore, "uwb", 1), TDOA_TYPE))
    with pytest.raises(KeyError, match="rate"):
        bulk_columns([raw], typestore.fielddefs, TDOA_TYPE, ("rate",), cdr=True)


def test_a_bag_whose_tdoa_type_holds_a_sequence_still_reads_every_message(tmp_path):
    typestore = get_typestore(Stores.ROS2_JAZZY)
    definition = ("std_msgs/Header header\nuint8 anchor_a\nuint8 anchor_b\nfloat64 distance_diff\n"
                  "float64 variance\nuint8[] raw_timestamps\n")
    typestore.register(get_types_from_msg(definition, TDOA_TYPE))
    types = typestore.types
    with Writer(tmp_path / "bag", version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection("/tdoa", TDOA_TYPE, typestore=typestore)
        for k in range(1, 6):
            header = types["std_msgs/msg/Header"](stamp=types["builtin_interfaces/msg/Time"](sec=k, nanosec=0),
                                                  frame_id="uwb")
            message = types[TDOA_TYPE](header=header, anchor_a=0, anchor_b=k, distance_diff=0.5 * k, variance=0.0,
                                       raw_timestamps=np.arange(k, dtype=np.uint8))
            writer.write(connection, k * 1_000_000_000, typestore.serialize_cdr(message, TDOA_TYPE))
    rows = read_topic_rows(tmp_path / "bag", ["/tdoa"])["/tdoa"]
    assert rows.tolist() == [[float(k), 0.0, float(k), 0.5 * k, 0.0] for k in range(1, 6)]


def test_messages_serialised_in_bulk_are_the_bytes_rosbags_serialises():
    typestore = project_typestore()
    messages = [tdoa_message(typestore, "uwb_tag", k) for k in range(20)]
    columns = deserialised_columns(messages, TDOA_FIELDS)
    rows = bulk_serialised(bytes(typestore.serialize_cdr(messages[0], TDOA_TYPE)), typestore.fielddefs, TDOA_TYPE,
                           columns, cdr=True)
    assert [row.tobytes() for row in rows] == [bytes(typestore.serialize_cdr(m, TDOA_TYPE)) for m in messages]


def test_an_array_field_is_serialised_in_bulk_row_by_row():
    typestore = project_typestore()
    types = typestore.types
    covariances = np.arange(3 * 36, dtype=float).reshape(3, 36)

    def pose(covariance):
        header = types["std_msgs/msg/Header"](stamp=types["builtin_interfaces/msg/Time"](sec=1, nanosec=2),
                                              frame_id="map")
        return types["geometry_msgs/msg/PoseWithCovarianceStamped"](
            header=header, pose=types["geometry_msgs/msg/PoseWithCovariance"](
                pose=types["geometry_msgs/msg/Pose"](position=types["geometry_msgs/msg/Point"](x=1.0, y=2.0, z=3.0),
                                                     orientation=types["geometry_msgs/msg/Quaternion"](
                                                         x=0.0, y=0.0, z=0.0, w=1.0)),
                covariance=covariance))

    msgtype = "geometry_msgs/msg/PoseWithCovarianceStamped"
    rows = bulk_serialised(bytes(typestore.serialize_cdr(pose(np.zeros(36)), msgtype)), typestore.fielddefs, msgtype,
                           {"pose.covariance": covariances}, cdr=True)
    assert [row.tobytes() for row in rows] == [bytes(typestore.serialize_cdr(pose(c), msgtype)) for c in covariances]
