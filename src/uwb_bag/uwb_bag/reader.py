"""Read flights from ROS 1 `.bag` and ROS 2 (sqlite3 / MCAP) bags into plain arrays.

rosbags reads the messages; only the fields the replay needs are kept, as rows of floats,
decoded in bulk from the serialised bytes (`columns`), with the log time each message was
recorded at (its arrival: a replay feeds the estimator in that order, as the live node was fed).

Several bags are one recording split by `rosbag record --split`: refused when they are not
(they overlap in time, or a pause lies between them), since merging two flights gives a
plausible-looking but meaningless estimate.
"""

from __future__ import annotations

import contextlib
import itertools
import pathlib
from collections.abc import Sequence
from dataclasses import dataclass
from operator import attrgetter

import numpy as np
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.typesys import Stores, get_typestore

from uwb_bag.columns import bulk_columns
from uwb_common.core.imu import ACCEL_UNITS_TO_M_S2, GYRO_UNITS_TO_RAD_S


class BagError(RuntimeError):
    """The bag cannot be replayed; the message says why and what the bag holds."""


@dataclass(frozen=True)
class TopicLayout:
    tdoa_topic: str
    imu_topic: str
    truth_topic: str | None
    accel_scale: float  # to m/s²
    gyro_scale: float  # to rad/s
    truth_required: bool = True  # a truth topic named but absent is an error, not silence


# UTIL's IMU reports specific force in g (standard gravity) and rates in deg/s.
UTIL_LAYOUT = TopicLayout("/tdoa_data", "/imu_data", "/pose_data", ACCEL_UNITS_TO_M_S2["g"],
                          GYRO_UNITS_TO_RAD_S["deg/s"], truth_required=False)


def project_layout(tdoa_topic: str = "/tdoa", imu_topic: str = "/imu", truth_topic: str | None = None,
                   accel_scale: float = 1.0, gyro_scale: float = 1.0) -> TopicLayout:
    """The project's own topics (lps_driver_node publishes `tdoa` and `imu`): uwb_tdoa_msgs/Tdoa,
    an Imu in SI units unless scales to m/s² and rad/s are given."""
    return TopicLayout(tdoa_topic, imu_topic, truth_topic, accel_scale, gyro_scale)


# rosbag's --split closes one file and opens the next between two messages: the parts of one
# recording follow each other without overlap or pause (s, for the stamps' rounding and jitter).
SPLIT_SLACK_S = 1.0


@dataclass(frozen=True)
class Flight:
    """Rows in the order they were recorded; the arrival times are the log times (ns), None for
    a flight that was never recorded (simulated: stamp order is arrival order)."""

    imu: np.ndarray  # (n, 7): stamp s, specific force m/s² (3), rate rad/s (3), body frame
    tdoa: np.ndarray  # (m, 5): stamp s, anchor a, anchor b, distance_diff m, variance m² (0 = configured)
    truth: np.ndarray | None  # (k, 4): stamp s, position m (3)
    imu_arrival_ns: np.ndarray | None = None  # (n,) int64
    tdoa_arrival_ns: np.ndarray | None = None  # (m,) int64
    truth_arrival_ns: np.ndarray | None = None  # (k,) int64


# message type → the fields of its row after the stamp (s), in order; None: a column of zeros
# (cf_msgs' Tdoa carries no variance: the consumer's configured noise).
_STAMP_FIELDS = ("header.stamp.sec", "header.stamp.nanosec")
_IMU_TYPES = {"sensor_msgs/msg/Imu": ("linear_acceleration.x", "linear_acceleration.y", "linear_acceleration.z",
                                      "angular_velocity.x", "angular_velocity.y", "angular_velocity.z")}
_TDOA_TYPES = {"cf_msgs/msg/Tdoa": ("idA", "idB", "data", None),
               "uwb_tdoa_msgs/msg/Tdoa": ("anchor_a", "anchor_b", "distance_diff", "variance")}
_POSE_WITH_COVARIANCE = ("pose.pose.position.x", "pose.pose.position.y", "pose.pose.position.z")
_TRUTH_TYPES = {"geometry_msgs/msg/PoseWithCovarianceStamped": _POSE_WITH_COVARIANCE,
                "geometry_msgs/msg/PoseStamped": ("pose.position.x", "pose.position.y", "pose.position.z")}
# Anything read_topic_rows reads: an estimate (Odometry) gives the same rows as the truth.
_ROW_TYPES = {**_IMU_TYPES, **_TDOA_TYPES, **_TRUTH_TYPES, "nav_msgs/msg/Odometry": _POSE_WITH_COVARIANCE}


def read_flight(paths: Sequence[str | pathlib.Path], layout: TopicLayout) -> Flight:
    """All IMU, TDOA and (when the layout names one and it is present) truth messages."""
    paths = [pathlib.Path(path) for path in paths]
    missing = [str(path) for path in paths if not path.exists()]
    if missing:
        raise BagError(f"bag not found: {', '.join(missing)}")
    source = ", ".join(map(str, paths))
    with _reader(paths, source) as reader:
        check_one_recording(reader.readers)
        rows, log_times = _read_rows(reader, _wanted_topics(reader, layout, source), source)
    return _flight_of(rows, log_times, layout)


def read_topic_rows(path: pathlib.Path, topics: Sequence[str]) -> dict[str, np.ndarray]:
    """Per topic, the rows of its messages in recorded order, by their type: IMU as
    `Flight.imu` (in the bag's units), TDOA as `Flight.tdoa`, a pose or odometry as
    (stamp s, x, y, z); BagError when a topic is absent or of another type."""
    return read_topic_rows_and_log_times(path, topics)[0]


def read_topic_rows_and_log_times(path: pathlib.Path,
                                  topics: Sequence[str]) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """`read_topic_rows` and, per topic, each message's log time (ns, int64): when the
    recorder received it."""
    source = str(path)
    with _reader([pathlib.Path(path)], source) as reader:
        available = {connection.topic: connection.msgtype for connection in reader.connections}
        absent = [topic for topic in topics if topic not in available]
        if absent:
            raise BagError(f"{source}: missing topic(s) {', '.join(absent)}")
        unreadable = [f"{topic} ({available[topic]})" for topic in topics if available[topic] not in _ROW_TYPES]
        if unreadable:
            raise BagError(f"{source}: no rows are read from {', '.join(unreadable)}")
        wanted = {topic: {available[topic]: _ROW_TYPES[available[topic]]} for topic in topics}
        return _read_rows(reader, wanted, source)


def read_messages(path: pathlib.Path, topics: Sequence[str]) -> tuple[list, dict[str, int]]:
    """(topic, log time ns, deserialised message) of `topics`' messages in recorded order, and
    the bag's message count per topic (every topic it holds): for messages with no row layout
    (diagnostics, say)."""
    with _reader([pathlib.Path(path)], str(path)) as reader:
        counts: dict[str, int] = {}
        for connection in reader.connections:
            counts[connection.topic] = counts.get(connection.topic, 0) + connection.msgcount
        chosen = [connection for connection in reader.connections if connection.topic in topics]
        messages = [(connection.topic, log_time_ns, reader.deserialize(raw, connection.msgtype))
                    for connection, log_time_ns, raw in reader.messages(connections=chosen)]
    return messages, counts


def check_one_recording(readers) -> None:
    """BagError unless the bags (rosbags readers, open) are consecutive parts of one recording."""
    spans = sorted((reader.start_time, reader.end_time, reader.path) for reader in readers if reader.message_count)
    for (_, end_ns, path), (start_ns, _, next_path) in itertools.pairwise(spans):
        between_s = (start_ns - end_ns) * 1e-9
        if abs(between_s) > SPLIT_SLACK_S:
            relation = (f"overlap by {-between_s:.1f} s" if between_s < 0
                        else f"are {between_s:.1f} s apart")
            raise BagError(f"{path} and {next_path} {relation}: they are not parts of one split recording "
                           "(replay or play each flight on its own)")


def check_readable(path: str | pathlib.Path) -> None:
    """BagError naming the problem unless rosbags opens `path` (its index is read, no message)."""
    with _reader([pathlib.Path(path)], str(path)):
        pass


@contextlib.contextmanager
def _reader(paths: list[pathlib.Path], source: str):
    try:
        with AnyReader(paths, default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            yield reader
    except (AnyReaderError, OSError) as error:  # OSError: e.g. a directory without a ROS 2 bag's metadata
        raise BagError(f"cannot read {source}: {error}") from None


def _wanted_topics(reader: AnyReader, layout: TopicLayout, source: str) -> dict[str, dict]:
    """Topic → {message type → its row's fields}; BagError when the bag lacks or mistypes one."""
    available = {connection.topic: connection.msgtype for connection in reader.connections}
    listing = ", ".join(f"{topic} ({msgtype})" for topic, msgtype in sorted(available.items())) or "nothing"
    wanted = {layout.imu_topic: _IMU_TYPES, layout.tdoa_topic: _TDOA_TYPES}
    if layout.truth_topic is not None and (layout.truth_topic in available or layout.truth_required):
        wanted[layout.truth_topic] = _TRUTH_TYPES
    absent = [topic for topic in wanted if topic not in available]
    if absent:
        raise BagError(f"{source}: missing topic(s) {', '.join(absent)}; the bag holds: {listing}")
    for topic, types in wanted.items():
        if available[topic] not in types:
            raise BagError(f"{source}: topic {topic} has type {available[topic]}, "
                           f"expected one of {', '.join(sorted(types))}")
    return wanted


def _read_rows(reader: AnyReader, wanted: dict[str, dict],
               source: str) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Per topic: the rows (stamp s, then its type's fields), and the log times (ns, int64)
    they were recorded at."""
    connections = [connection for connection in reader.connections if connection.topic in wanted]
    raws: dict[str, list] = {topic: [] for topic in wanted}
    log_times: dict[str, list] = {topic: [] for topic in wanted}
    for connection, log_time_ns, raw in reader.messages(connections=connections):
        raws[connection.topic].append(raw)
        log_times[connection.topic].append(log_time_ns)
    msgtypes = {topic: {connection.msgtype for connection in connections if connection.topic == topic}
                for topic in wanted}
    rows = {}
    for topic, types in wanted.items():
        if len(msgtypes[topic]) > 1:
            raise BagError(f"{source}: topic {topic} has several types: {', '.join(sorted(msgtypes[topic]))}")
        msgtype = msgtypes[topic].pop()
        rows[topic] = _rows(reader, raws[topic], topic, msgtype, types[msgtype], source)
    return rows, {topic: np.array(times, dtype=np.int64) for topic, times in log_times.items()}


def _rows(reader: AnyReader, raws: list, topic: str, msgtype: str, fields: tuple, source: str) -> np.ndarray:
    """The rows of one topic's messages: read in bulk from their bytes where their layout is
    fixed (`columns`), else deserialised one by one; both ways give the same numbers."""
    wanted = [*_STAMP_FIELDS, *(field for field in fields if field is not None)]
    try:
        columns = bulk_columns(raws, reader.typestore.fielddefs, msgtype, wanted, cdr=reader.is2)
        if columns is None:
            messages = [reader.deserialize(raw, msgtype) for raw in raws]
            columns = {field: np.array([attrgetter(field)(message) for message in messages], dtype=float)
                       for field in wanted}
    except (KeyError, AttributeError) as error:
        # The bag's own definition of the type lacks a field the replay reads.
        raise BagError(f"{source}: {topic} ({msgtype}) lacks a field the replay needs: {error}") from None
    stamp_s = columns[_STAMP_FIELDS[0]] + columns[_STAMP_FIELDS[1]] * 1e-9
    zeros = np.zeros(len(raws))
    return np.column_stack([stamp_s, *(zeros if field is None else columns[field] for field in fields)])


def _flight_of(rows: dict, log_times: dict, layout: TopicLayout) -> Flight:
    """The flight of the rows and log times (ns) of each topic."""
    imu = rows[layout.imu_topic]
    imu[:, 1:4] *= layout.accel_scale
    imu[:, 4:7] *= layout.gyro_scale
    tdoa = rows[layout.tdoa_topic]
    truth = truth_arrival_ns = None
    if len(rows.get(layout.truth_topic, ())):
        truth = rows[layout.truth_topic]
        truth_arrival_ns = log_times[layout.truth_topic]
    return Flight(imu, tdoa, truth, log_times[layout.imu_topic], log_times[layout.tdoa_topic], truth_arrival_ns)
