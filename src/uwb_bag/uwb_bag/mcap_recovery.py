"""A damaged ROS 2 MCAP bag read front to back, for playing what it holds before the damage.

rosbags opens an MCAP file from its summary at the end; a recording cut short (the recorder
killed, the disk full) has none, and rosbags refuses it whole. The `mcap` library's stream
reader reads records in file order instead, so everything up to the cut is still there.
`SequentialMcapReader` offers the part of rosbags' AnyReader interface that `BagPlayback`
uses; where the stream breaks, `messages` raises McapDamageError after the last good message.
"""

from __future__ import annotations

import pathlib
from collections.abc import Iterator
from typing import NamedTuple

from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from rosbags.interfaces import ConnectionExtRosbag2
from rosbags.typesys import get_types_from_msg

from uwb_bag.typestore import project_typestore


class McapDamageError(RuntimeError):
    """The MCAP stream ends in damage; the message says where and what."""


class _Connection(NamedTuple):
    id: int
    topic: str
    msgtype: str
    ext: ConnectionExtRosbag2


def mcap_file_of(path: pathlib.Path) -> pathlib.Path | None:
    """The .mcap file of a bag path (the file itself, or the one in a bag directory), else None."""
    if path.suffix == ".mcap" and path.is_file():
        return path
    files = sorted(path.glob("*.mcap")) if path.is_dir() else []
    return files[0] if len(files) == 1 else None


class SequentialMcapReader:
    def __init__(self, path: pathlib.Path) -> None:
        self._path = path
        self.typestore = project_typestore()
        self.connections: list[_Connection] = []
        self.start_time = self.end_time = None
        for record in self._records():  # one pass to learn the channels and the time span
            if isinstance(record, Message):
                self.start_time = record.log_time if self.start_time is None else self.start_time
                self.end_time = record.log_time
        if self.start_time is None:
            raise McapDamageError(f"{path}: no message could be read")

    def _records(self, on_damage=None) -> Iterator[object]:
        schemas: dict[int, Schema] = {}
        with self._path.open("rb") as stream:
            try:
                for record in StreamReader(stream).records:
                    if isinstance(record, Schema):
                        schemas[record.id] = record
                    elif isinstance(record, Channel) and record.id not in {c.id for c in self.connections}:
                        self._add_connection(record, schemas[record.schema_id])
                    yield record
            except (McapError, ValueError, KeyError) as error:
                if on_damage is not None:
                    on_damage(error)

    def _add_connection(self, channel: Channel, schema: Schema) -> None:
        if schema.name not in self.typestore.fielddefs:
            self.typestore.register(get_types_from_msg(schema.data.decode(), schema.name))
        self.connections.append(_Connection(channel.id, channel.topic, schema.name,
                                            ConnectionExtRosbag2(channel.message_encoding, [])))

    def deserialize(self, raw: bytes, msgtype: str):
        return self.typestore.deserialize_cdr(raw, msgtype)

    def messages(self, connections, start: int | None = None, stop: int | None = None):
        """(connection, log time ns, CDR) in file order; McapDamageError where the stream breaks."""
        wanted = {connection.id: connection for connection in connections}
        damage: list[Exception] = []
        for record in self._records(on_damage=damage.append):
            if (isinstance(record, Message) and record.channel_id in wanted
                    and (start is None or record.log_time >= start) and (stop is None or record.log_time < stop)):
                yield wanted[record.channel_id], record.log_time, record.data
        if damage:
            raise McapDamageError(f"the recording is cut short or damaged: {type(damage[0]).__name__} "
                             f"{damage[0]}".rstrip())

    def close(self) -> None:
        """Nothing stays open between passes."""
