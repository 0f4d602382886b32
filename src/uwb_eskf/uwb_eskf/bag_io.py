"""Read flights from ROS 1 `.bag` and ROS 2 (sqlite3 / MCAP) bags into plain arrays.

rosbags reads and deserialises every message (≈6 µs each); only the fields the replay
needs are kept, as rows of floats.
"""

from __future__ import annotations

import pathlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.typesys import Stores, get_typestore

from uwb_eskf.core.measurements import ACCEL_UNITS_TO_M_S2, GYRO_UNITS_TO_RAD_S


class BagError(RuntimeError):
    """The bag cannot be replayed; the message says why and what the bag holds."""


@dataclass(frozen=True)
class TopicLayout:
    tdoa_topic: str
    imu_topic: str
    truth_topic: str | None
    accel_scale: float  # to m/s²
    gyro_scale: float  # to rad/s


# UTIL's IMU reports specific force in g (standard gravity) and rates in deg/s.
UTIL_LAYOUT = TopicLayout("/tdoa_data", "/imu_data", "/pose_data", ACCEL_UNITS_TO_M_S2["g"],
                          GYRO_UNITS_TO_RAD_S["deg/s"])


def project_layout(tdoa_topic: str = "/tdoa", imu_topic: str = "/imu",
                   truth_topic: str | None = None) -> TopicLayout:
    """The project's own topics (lps_driver_node publishes `tdoa` and `imu`): uwb_tdoa_msgs/Tdoa, SI Imu."""
    return TopicLayout(tdoa_topic, imu_topic, truth_topic, 1.0, 1.0)


@dataclass(frozen=True)
class Flight:
    imu: np.ndarray  # (n, 7): stamp s, specific force m/s² (3), rate rad/s (3), body frame
    tdoa: np.ndarray  # (m, 5): stamp s, anchor a, anchor b, distance_diff m, variance m² (0 = configured)
    truth: np.ndarray | None  # (k, 4): stamp s, position m (3)


def _imu_row(msg) -> tuple[float, ...]:
    a, w = msg.linear_acceleration, msg.angular_velocity
    return (_msg_stamp(msg), a.x, a.y, a.z, w.x, w.y, w.z)


def _cf_tdoa_row(msg) -> tuple[float, ...]:
    return (_msg_stamp(msg), msg.idA, msg.idB, msg.data, 0.0)


def _uwb_tdoa_row(msg) -> tuple[float, ...]:
    return (_msg_stamp(msg), msg.anchor_a, msg.anchor_b, msg.distance_diff, msg.variance)


def _pose_row(msg) -> tuple[float, ...]:
    position = msg.pose.position
    return (_msg_stamp(msg), position.x, position.y, position.z)


def _pose_with_covariance_row(msg) -> tuple[float, ...]:
    position = msg.pose.pose.position
    return (_msg_stamp(msg), position.x, position.y, position.z)


def _msg_stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


# message type → the row kept from a deserialised message
_IMU_TYPES = {"sensor_msgs/msg/Imu": _imu_row}
_TDOA_TYPES = {"cf_msgs/msg/Tdoa": _cf_tdoa_row, "uwb_tdoa_msgs/msg/Tdoa": _uwb_tdoa_row}
_TRUTH_TYPES = {"geometry_msgs/msg/PoseWithCovarianceStamped": _pose_with_covariance_row,
                "geometry_msgs/msg/PoseStamped": _pose_row}


def read_flight(paths: Sequence[str | pathlib.Path], layout: TopicLayout) -> Flight:
    """All IMU, TDOA and (when the layout names one and it is present) truth messages."""
    paths = [pathlib.Path(path) for path in paths]
    missing = [str(path) for path in paths if not path.exists()]
    if missing:
        raise BagError(f"bag not found: {', '.join(missing)}")
    try:
        with AnyReader(paths, default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            return _read(reader, layout, ", ".join(map(str, paths)))
    except (AnyReaderError, OSError) as error:  # OSError: e.g. a directory without a ROS 2 bag's metadata
        raise BagError(f"cannot read {', '.join(map(str, paths))}: {error}") from None


def _read(reader: AnyReader, layout: TopicLayout, source: str) -> Flight:
    available = {connection.topic: connection.msgtype for connection in reader.connections}
    listing = ", ".join(f"{topic} ({msgtype})" for topic, msgtype in sorted(available.items())) or "nothing"
    wanted = {layout.imu_topic: _IMU_TYPES, layout.tdoa_topic: _TDOA_TYPES}
    if layout.truth_topic is not None and layout.truth_topic in available:
        wanted[layout.truth_topic] = _TRUTH_TYPES
    absent = [topic for topic in (layout.imu_topic, layout.tdoa_topic) if topic not in available]
    if absent:
        raise BagError(f"{source}: missing topic(s) {', '.join(absent)}; the bag holds: {listing}")
    for topic, types in wanted.items():
        if available[topic] not in types:
            raise BagError(f"{source}: topic {topic} has type {available[topic]}, "
                           f"expected one of {', '.join(sorted(types))}")
    connections = [connection for connection in reader.connections if connection.topic in wanted]
    rows: dict[str, list] = {topic: [] for topic in wanted}
    deserialize = reader.deserialize
    for connection, _, raw in reader.messages(connections=connections):
        message = deserialize(raw, connection.msgtype)
        try:
            row = wanted[connection.topic][connection.msgtype](message)
        except AttributeError as error:
            # The bag's own definition of the type lacks a field the replay reads.
            raise BagError(f"{source}: {connection.topic} ({connection.msgtype}) lacks a field the replay needs: "
                           f"{error}") from None
        rows[connection.topic].append(row)
    imu = np.array(rows[layout.imu_topic], dtype=float).reshape(-1, 7)
    imu[:, 1:4] *= layout.accel_scale
    imu[:, 4:7] *= layout.gyro_scale
    tdoa = np.array(rows[layout.tdoa_topic], dtype=float).reshape(-1, 5)
    truth = None
    if rows.get(layout.truth_topic):
        truth = np.array(rows[layout.truth_topic], dtype=float).reshape(-1, 4)
    return Flight(imu, tdoa, truth)

