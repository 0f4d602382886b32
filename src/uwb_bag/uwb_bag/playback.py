"""What `play` publishes: a recording's messages as ROS 2 CDR, in log-time order, ROS-free.

ROS 1 and ROS 2 bags are read with rosbags; ROS 2 CDR passes through untouched, ROS 1 data
goes through rosbags' own ROS 1 → ROS 2 converter (`rosbags.convert`). The `util` profile
republishes the UTIL layout as the project's topics: `/tdoa_data` (cf_msgs/Tdoa) as `tdoa`
(uwb_tdoa_msgs/Tdoa), `/imu_data` (g, deg/s) as SI `imu`, `/pose_data` as `truth`.

Damage found while playing (a corrupt chunk) ends the stream after the last good message
and is kept in `damage`, so the caller plays everything before it and then says what broke.
An MCAP bag rosbags cannot open (cut short: no summary) is read front to back with the
`mcap` library instead (`mcap_recovery`), up to the damage. A ROS 1 bag cut short has lost
its index, which rosbags needs: it is refused with the reason (`rosbag reindex` repairs it).
"""

from __future__ import annotations

import pathlib
import struct
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import NamedTuple

from rosbags.convert.converter import generate_message_converter
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.interfaces import ConnectionExtRosbag2
from rosbags.rosbag1 import ReaderError as Rosbag1ReaderError
from rosbags.rosbag2 import ReaderError as Rosbag2ReaderError
from rosbags.serde import SerdeError

from uwb_bag.mcap_recovery import McapDamageError, SequentialMcapReader, mcap_file_of
from uwb_bag.reader import UTIL_LAYOUT, BagError, check_one_recording
from uwb_bag.typestore import TDOA_TYPE, project_typestore

IMU_TYPE = "sensor_msgs/msg/Imu"
# What a damaged bag raises while its messages are read (the index read fine).
_DAMAGE = (AnyReaderError, Rosbag1ReaderError, Rosbag2ReaderError, SerdeError, OSError, EOFError, ValueError,
           struct.error, RuntimeError)

Converter = Callable[[bytes], bytes]


class PlayedTopic(NamedTuple):
    source: str  # topic in the bag
    name: str  # topic it is published on (profile and remapping applied, before any namespace)
    msgtype: str  # ROS 2 type published


class BagPlayback:
    def __init__(self, paths: Sequence[pathlib.Path], profile: str = "project", topics: Sequence[str] = (),
                 remaps: Mapping[str, str] | None = None,
                 is_publishable: Callable[[str], bool] = lambda msgtype: True) -> None:
        """`topics`: only these bag topics (all when empty); `remaps`: source → published name;
        `is_publishable(msgtype)`: whether the caller can publish that type (others are
        skipped and listed in `skipped`)."""
        missing = [str(path) for path in paths if not pathlib.Path(path).exists()]
        if missing:
            raise BagError(f"bag not found: {', '.join(missing)}")
        self._source = ", ".join(map(str, paths))
        self._typestore = project_typestore()
        self.damage: str | None = None
        self.read_front_to_back = False  # True: a damaged MCAP read without its summary
        self._reader = self._open([pathlib.Path(path) for path in paths])
        self.skipped: dict[str, str] = {}
        available = {connection.topic for connection in self._reader.connections}
        unknown = sorted(set(topics) - available)
        if unknown:
            self.close()
            raise BagError(f"{self._source}: no topic(s) {', '.join(unknown)}; "
                           f"the bag holds {', '.join(sorted(available))}")
        self.topics: list[PlayedTopic] = []
        self._routes = {}  # connection id -> (topic index, converter)
        for connection in self._reader.connections:
            if topics and connection.topic not in topics:
                continue
            route = self._route(connection, profile, dict(remaps or {}), is_publishable)
            if route is not None:
                self._routes[connection.id] = route
        if not self._routes:
            self.close()
            raise BagError(f"{self._source}: nothing to play ({self._skipped_text() or 'no topics'})")

    def _open(self, paths: list[pathlib.Path]):
        try:
            reader = AnyReader(paths, default_typestore=self._typestore)
            reader.open()
        except (AnyReaderError, OSError) as error:
            mcap_file = mcap_file_of(paths[0]) if len(paths) == 1 else None
            if mcap_file is None:
                raise BagError(f"cannot read {self._source}: {error}") from None
            try:
                reader = SequentialMcapReader(mcap_file)
            except (McapDamageError, OSError) as damage:
                raise BagError(f"cannot read {self._source}: {error}; front to back: {damage}") from None
            self.read_front_to_back = True
            return reader
        try:
            check_one_recording(reader.readers)
        except BagError:
            reader.close()
            raise
        return reader

    @property
    def start_ns(self) -> int:
        return self._reader.start_time

    @property
    def end_ns(self) -> int:
        return self._reader.end_time

    def _route(self, connection, profile: str, remaps: dict[str, str], is_publishable):
        if profile == "util":
            util = self._util_route(connection)
            if util is None:
                self.skipped[connection.topic] = "not part of the UTIL profile"
                return None
            name, msgtype, convert = util
        else:
            name, msgtype = connection.topic, connection.msgtype
        if not is_publishable(msgtype):
            self.skipped[connection.topic] = f"type {msgtype} is not installed"
            return None
        if profile != "util":
            convert = self._passthrough(connection)
        name = remaps.get(connection.topic, remaps.get(name, name))
        played = PlayedTopic(connection.topic, name, msgtype)
        if played not in self.topics:
            self.topics.append(played)
        return self.topics.index(played), convert

    def _passthrough(self, connection) -> Converter:
        if isinstance(connection.ext, ConnectionExtRosbag2):
            return bytes
        to_cdr = generate_message_converter(self._reader.typestore, self._typestore, connection.msgtype,
                                            connection.msgtype, {}, src_is2=False, dst_is2=True)
        return lambda raw: bytes(to_cdr(raw))

    def _util_route(self, connection) -> tuple[str, str, Converter] | None:
        deserialize, serialize = self._reader.deserialize, self._typestore.serialize_cdr
        msgtype = connection.msgtype
        if connection.topic == UTIL_LAYOUT.tdoa_topic:
            tdoa = self._typestore.types[TDOA_TYPE]

            def convert_tdoa(raw: bytes) -> bytes:
                message = deserialize(raw, msgtype)
                return bytes(serialize(tdoa(header=message.header, anchor_a=message.idA, anchor_b=message.idB,
                                            distance_diff=float(message.data), variance=0.0), TDOA_TYPE))

            return "tdoa", TDOA_TYPE, convert_tdoa
        if connection.topic == UTIL_LAYOUT.imu_topic:
            accel_scale, gyro_scale = UTIL_LAYOUT.accel_scale, UTIL_LAYOUT.gyro_scale

            def convert_imu(raw: bytes) -> bytes:
                message = deserialize(raw, msgtype)
                for vector, scale in ((message.linear_acceleration, accel_scale),
                                      (message.angular_velocity, gyro_scale)):
                    vector.x, vector.y, vector.z = vector.x * scale, vector.y * scale, vector.z * scale
                return bytes(serialize(message, IMU_TYPE))

            return "imu", IMU_TYPE, convert_imu
        if connection.topic == UTIL_LAYOUT.truth_topic:
            return "truth", msgtype, self._passthrough(connection)
        return None

    def messages(self, start_ns: int | None = None, stop_ns: int | None = None) -> Iterator[tuple[int, int, bytes]]:
        """(log time ns, index into `topics`, CDR) from `start_ns` up to (excluding) `stop_ns`.
        Damage ends the stream; `damage` then says where and what. A whole-bag pass that
        yields fewer messages than the bag's index lists also counts as damage (a damaged
        chunk can lose messages without an error)."""
        connections = [c for c in self._reader.connections if c.id in self._routes]
        last_ns, played = None, 0
        try:
            for connection, log_time_ns, raw in self._reader.messages(connections=connections, start=start_ns,
                                                                     stop=stop_ns):
                index, convert = self._routes[connection.id]
                data = convert(raw)
                last_ns, played = log_time_ns, played + 1
                yield log_time_ns, index, data
        except _DAMAGE as error:
            after = "at its start" if last_ns is None else f"after log time {last_ns * 1e-9:.3f} s"
            self.damage = f"{self._source} is damaged {after}: {error or type(error).__name__}"
            return
        listed = sum(getattr(connection, "msgcount", 0) for connection in connections)
        whole = (start_ns is None or start_ns <= self.start_ns) and (stop_ns is None or stop_ns > self.end_ns)
        if whole and played < listed:
            self.damage = (f"{self._source} is damaged: its index lists {listed} messages of the played topics, "
                           f"{listed - played} of them could not be read")

    def _skipped_text(self) -> str:
        return "; ".join(f"{topic}: {reason}" for topic, reason in sorted(self.skipped.items()))

    def close(self) -> None:
        self._reader.close()
