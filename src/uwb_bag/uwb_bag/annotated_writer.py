"""A ROS 2 MCAP bag that describes itself: rosbags writes the bag, `mcap` writes its file.

rosbags' writer keeps the rosbag2 layout (directory, metadata.yaml, QoS, type hashes) that
`ros2 bag play` needs but has no way to store anything besides messages. Its storage is a
plug-in, so this one writes the .mcap with the `mcap` library instead, which can also hold
metadata records and attachments: the run's report and parameters travel inside the file,
and Foxglove shows them next to the topics.
"""

from __future__ import annotations

import functools
import pathlib
from collections.abc import Mapping
from importlib.metadata import version
from types import MappingProxyType
from typing import ClassVar

from mcap.writer import CompressionType
from mcap.writer import Writer as McapFileWriter
from rosbags.interfaces import Connection, MessageDefinitionFormat
from rosbags.rosbag2 import StoragePlugin, Writer


class AnnotatedMcapStorage:
    """rosbags' StorageWriter protocol over mcap.writer.Writer, plus metadata and attachments."""

    def __init__(self, path: pathlib.Path, compression, file_stem: str | None = None) -> None:
        self.path = path / f"{file_stem or path.name}.mcap"
        self._file = self.path.open("xb")
        self._mcap = McapFileWriter(self._file, compression=CompressionType.NONE)
        self._mcap.start(profile="ros2", library=f"uwb_bag with mcap {version('mcap')}")
        self._schema_ids: dict[str, int] = {}
        self._channel_ids: dict[int, int] = {}
        self._metadata: list[tuple[str, dict[str, str]]] = []
        self._attachments: list[tuple[str, str, bytes]] = []

    def add_metadata(self, name: str, values: dict[str, str]) -> None:
        """A metadata record, written when the bag is closed."""
        self._metadata.append((name, values))

    def add_attachment(self, name: str, media_type: str, data: bytes) -> None:
        """An attached file, written when the bag is closed."""
        self._attachments.append((name, media_type, data))

    def add_msgtype(self, connection: Connection) -> None:
        encoding = "ros2msg" if connection.msgdef.format == MessageDefinitionFormat.MSG else "ros2idl"
        self._schema_ids[connection.msgtype] = self._mcap.register_schema(
            connection.msgtype, encoding, connection.msgdef.data.encode())

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        self._channel_ids[connection.id] = self._mcap.register_channel(
            connection.topic, connection.ext.serialization_format, self._schema_ids[connection.msgtype],
            {"offered_qos_profiles": offered_qos_profiles})

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        self._mcap.add_message(self._channel_ids[connection.id], timestamp, bytes(data), timestamp)

    def close(self, version: int, metadata: str) -> None:
        # The record rosbag2's own MCAP storage writes, so the file alone reads as a bag.
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": metadata})
        for name, values in self._metadata:
            self._mcap.add_metadata(name, values)
        for name, media_type, data in self._attachments:
            self._mcap.add_attachment(0, 0, name, media_type, data)
        self._mcap.finish()
        self._file.close()

    def abort(self) -> None:
        self._file.close()


class AnnotatedBagWriter(Writer):
    """rosbags' rosbag2 Writer (MCAP only) whose `storage` takes metadata and attachments."""

    STORAGE_PLUGINS: ClassVar[Mapping[StoragePlugin, type]] = MappingProxyType(
        {StoragePlugin.MCAP: AnnotatedMcapStorage})

    def __init__(self, path: pathlib.Path, file_stem: str | None = None) -> None:
        """`file_stem` names the .mcap in the bag directory (default: the directory's name). A bag
        written in a temporary directory and renamed when complete gives its final name here."""
        super().__init__(path, version=9, storage_plugin=StoragePlugin.MCAP)
        if file_stem is not None:  # Writer.open() builds its storage from this mapping
            self.STORAGE_PLUGINS = MappingProxyType(
                {StoragePlugin.MCAP: functools.partial(AnnotatedMcapStorage, file_stem=file_stem)})
