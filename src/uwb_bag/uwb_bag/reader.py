"""Read flights from ROS 1 `.bag` and ROS 2 (sqlite3 / MCAP) bags into plain arrays.

rosbags reads and deserialises every message (≈6 µs each); only the fields the replay
needs are kept, as rows of floats, with the log time each message was recorded at (its
arrival: a replay feeds the estimator in that order, as the live node was fed).

Several bags are one recording split by `rosbag record --split`: refused when they are not
(they overlap in time, or a pause lies between them), since merging two flights gives a
plausible-looking but meaningless estimate.
"""

from __future__ import annotations

import contextlib
import itertools
import multiprocessing
import pathlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.typesys import Stores, get_typestore

from uwb_common.core.imu import ACCEL_UNITS_TO_M_S2, GYRO_UNITS_TO_RAD_S
from uwb_common.core.signals import as_worker_process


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
# Anything read_topic_rows reads: an estimate (Odometry) gives the same rows as the truth.
_ROW_TYPES = {**_IMU_TYPES, **_TDOA_TYPES, **_TRUTH_TYPES, "nav_msgs/msg/Odometry": _pose_with_covariance_row}
_ROW_WIDTHS = {**dict.fromkeys(_IMU_TYPES, 7), **dict.fromkeys(_TDOA_TYPES, 5), **dict.fromkeys(_TRUTH_TYPES, 4),
               "nav_msgs/msg/Odometry": 4}


def read_flight(paths: Sequence[str | pathlib.Path], layout: TopicLayout, workers: int = 1) -> Flight:
    """All IMU, TDOA and (when the layout names one and it is present) truth messages.

    With `workers` > 1 the recording's time span is cut into that many windows, each
    deserialised in a forked process (rosbags spends ≈ 10 µs on each message: most of a
    replay's reading time). Only for a process without threads of its own (a CLI): forking
    one that runs DDS threads can deadlock the child.
    """
    paths = [pathlib.Path(path) for path in paths]
    missing = [str(path) for path in paths if not path.exists()]
    if missing:
        raise BagError(f"bag not found: {', '.join(missing)}")
    source = ", ".join(map(str, paths))
    with _reader(paths, source) as reader:
        check_one_recording(reader.readers)
        wanted = _wanted_topics(reader, layout, source)
        if workers <= 1:
            return _flight_of(*_read_rows(reader, wanted, source, None, None), layout)
        edges = np.linspace(reader.start_time, reader.end_time + 1, workers + 1).round().astype(int).tolist()
    windows = [(paths, layout, source, start, stop) for start, stop in itertools.pairwise(edges)]
    with multiprocessing.get_context("fork").Pool(workers, initializer=as_worker_process) as pool:
        parts = pool.starmap(_read_window, windows)
    rows, log_times = ({topic: np.concatenate([part[k][topic] for part in parts]) for topic in parts[0][k]}
                       for k in (0, 1))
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
        rows, log_times = _read_rows(reader, wanted, source, None, None)
    return ({topic: np.array(rows[topic], dtype=float).reshape(-1, _ROW_WIDTHS[available[topic]]) for topic in topics},
            {topic: np.array(log_times[topic], dtype=np.int64) for topic in topics})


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


def _read_window(paths, layout: TopicLayout, source: str, start: int, stop: int):
    """The rows and log times of [start, stop) ns as arrays (in a worker process: arrays
    travel back faster than lists of tuples)."""
    with _reader(paths, source) as reader:
        rows, log_times = _read_rows(reader, _wanted_topics(reader, layout, source), source, start, stop)
    width = {layout.imu_topic: 7, layout.tdoa_topic: 5, layout.truth_topic: 4}
    return ({topic: np.array(values, dtype=float).reshape(-1, width[topic]) for topic, values in rows.items()},
            {topic: np.array(values, dtype=np.int64) for topic, values in log_times.items()})


def _wanted_topics(reader: AnyReader, layout: TopicLayout, source: str) -> dict[str, dict]:
    """Topic → {message type → row function}; BagError when the bag lacks or mistypes one."""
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


def _read_rows(reader: AnyReader, wanted: dict[str, dict], source: str, start: int | None,
               stop: int | None) -> tuple[dict[str, list], dict[str, list]]:
    """Per topic: the rows, and the log times (ns) they were recorded at."""
    connections = [connection for connection in reader.connections if connection.topic in wanted]
    rows: dict[str, list] = {topic: [] for topic in wanted}
    log_times: dict[str, list] = {topic: [] for topic in wanted}
    deserialize = reader.deserialize
    for connection, log_time_ns, raw in reader.messages(connections=connections, start=start, stop=stop):
        message = deserialize(raw, connection.msgtype)
        try:
            row = wanted[connection.topic][connection.msgtype](message)
        except AttributeError as error:
            # The bag's own definition of the type lacks a field the replay reads.
            raise BagError(f"{source}: {connection.topic} ({connection.msgtype}) lacks a field the replay needs: "
                           f"{error}") from None
        rows[connection.topic].append(row)
        log_times[connection.topic].append(log_time_ns)
    return rows, log_times


def _flight_of(rows: dict, log_times: dict, layout: TopicLayout) -> Flight:
    """The flight of rows and log times (ns) per topic (lists or arrays)."""
    imu = np.array(rows[layout.imu_topic], dtype=float).reshape(-1, 7)
    imu[:, 1:4] *= layout.accel_scale
    imu[:, 4:7] *= layout.gyro_scale
    tdoa = np.array(rows[layout.tdoa_topic], dtype=float).reshape(-1, 5)
    truth = truth_arrival_ns = None
    if len(rows.get(layout.truth_topic, ())):
        truth = np.array(rows[layout.truth_topic], dtype=float).reshape(-1, 4)
        truth_arrival_ns = np.asarray(log_times[layout.truth_topic], dtype=np.int64)
    return Flight(imu, tdoa, truth, np.asarray(log_times[layout.imu_topic], dtype=np.int64),
                  np.asarray(log_times[layout.tdoa_topic], dtype=np.int64), truth_arrival_ns)
