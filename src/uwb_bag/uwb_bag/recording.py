"""What `record` writes: messages as received (CDR, never deserialised) into a ROS 2 MCAP bag.

ROS-free: the node shell (`uwb_bag.ros.record`) hands over each message's bytes with its
receive time. The bag is the project's MCAP (`annotated_bag`: rosbags' rosbag2 layout, so
`ros2 bag play`, rosbags' AnyReader, `play` and `replay` read it), written in a temporary
directory beside the output and renamed when closed (`directory_written_atomically`): the
output directory appears whole or not at all, never half a bag that a re-run would refuse
as "output exists". A bag with no message is not kept.

Message definitions come from the project typestore (ROS 2 Jazzy plus uwb_tdoa_msgs) and,
for any other type, from the `.msg` files its package installed, so the bag describes every
type it holds the way `ros2 bag record` would.
"""

from __future__ import annotations

import contextlib
import pathlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

from rosbags.interfaces import Nodetype, Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.typesys import get_types_from_msg
from rosbags.typesys.base import TypesysError

from uwb_bag.annotated_writer import AnnotatedBagWriter
from uwb_bag.typestore import project_typestore
from uwb_common.core.errors import ConfigurationError
from uwb_common.core.output_files import check_writable, directory_written_atomically
from uwb_common.ros.paths import resolve_path

# The MCAP metadata record in which the recorder describes its own subscriptions.
RECORDING_METADATA = "uwb_bag.record"


class RecordingError(Exception):
    """The recording cannot be made as asked; the message (one line) says which part and why."""


class NothingRecorded(Exception):  # noqa: N818 - an outcome the caller reports, not a failure of the code
    """The recording ended before any message arrived; no bag was kept."""


@dataclass(frozen=True)
class RecordedTopic:
    name: str  # full topic name
    msgtype: str  # e.g. "sensor_msgs/msg/Imu"
    offered_qos: tuple[Qos, ...] = ()  # of its publishers, kept so that `ros2 bag play` offers the same


def check_new_output(path: pathlib.Path) -> None:
    """RecordingError unless `path` is free and a directory can be created beside it."""
    path = pathlib.Path(path)
    if path.exists() or path.is_symlink():
        raise RecordingError(f"output {path} exists; choose a new directory")
    blocking = next((parent for parent in path.parents if parent.exists()), None)
    if blocking is not None and not blocking.is_dir():
        raise RecordingError(f"cannot write output {path}: {blocking} is not a directory")
    try:
        check_writable(path, "output")
    except ConfigurationError as error:
        raise RecordingError(str(error)) from None


def offered_qos(history: int, depth: int, reliability: int, durability: int, deadline_ns: int, lifespan_ns: int,
                liveliness: int, liveliness_lease_duration_ns: int, avoid_ros_namespace_conventions: bool) -> Qos:
    """rosbags' Qos of a publisher's offered profile, from rmw's enum values and durations in ns
    (rosbags' enums number their members as rmw does; an infinite duration is INT64_MAX ns)."""
    return Qos(QosHistory(history), depth, QosReliability(reliability), QosDurability(durability),
               _qos_time(deadline_ns), _qos_time(lifespan_ns), QosLiveliness(liveliness),
               _qos_time(liveliness_lease_duration_ns), avoid_ros_namespace_conventions)


def _qos_time(nanoseconds: int) -> QosTime:
    return QosTime(*divmod(nanoseconds, 1_000_000_000))


@dataclass(frozen=True)
class SubscriptionPolicy:
    reliable: bool
    transient_local: bool
    unheard_publishers: int  # offered best effort to a reliable subscription: DDS never matches them

    def describe(self) -> str:
        return (f"{'reliable' if self.reliable else 'best effort'}"
                f"{', transient local' if self.transient_local else ''}")


def subscription_policy(mode: str, offered: Sequence[Qos]) -> SubscriptionPolicy:
    """How to subscribe to a topic whose publishers offer `offered`: `auto` as they offer
    (reliable only when every publisher is reliable, transient local only when every one is,
    as rosbag2 adapts), `sensor` best effort, `reliable` reliable; volatile unless auto chose
    otherwise."""
    if mode not in ("auto", "sensor", "reliable"):
        raise ValueError(f"unknown QoS mode {mode!r}")
    all_reliable = bool(offered) and all(qos.reliability == QosReliability.RELIABLE for qos in offered)
    reliable = mode == "reliable" or (mode == "auto" and all_reliable)
    transient_local = (mode == "auto" and bool(offered)
                       and all(qos.durability == QosDurability.TRANSIENT_LOCAL for qos in offered))
    unheard = sum(qos.reliability == QosReliability.BEST_EFFORT for qos in offered) if reliable else 0
    return SubscriptionPolicy(reliable, transient_local, unheard)


def typestore_for(msgtypes: Sequence[str]):
    """The project typestore plus the installed definition of every type in `msgtypes` it lacks
    (and of the types those refer to); RecordingError naming a type whose definition is not
    installed."""
    typestore = project_typestore()
    pending = [msgtype for msgtype in msgtypes if msgtype not in typestore.fielddefs]
    loaded: dict = {}
    while pending:
        msgtype = pending.pop()
        if msgtype in loaded or msgtype in typestore.fielddefs:
            continue
        definition = loaded[msgtype] = _installed_definition(msgtype)
        pending.extend(_referenced_types(definition[msgtype][1]))
    if loaded:
        typestore.register({name: fields for definition in loaded.values() for name, fields in definition.items()})
    return typestore


def _installed_definition(msgtype: str) -> dict:
    package, kind, name = msgtype.partition("/msg/")
    if not (package and kind and name):
        raise RecordingError(f"type {msgtype} is not a message type (expected <package>/msg/<Name>)")
    try:
        path = resolve_path(f"package://{package}/msg/{name}.msg")
        return get_types_from_msg(path.read_text(), msgtype)
    except (ConfigurationError, OSError) as error:
        raise RecordingError(f"no definition of {msgtype} is installed ({error})") from None
    except TypesysError as error:
        raise RecordingError(f"cannot parse the installed definition of {msgtype}: {error}") from None


def _referenced_types(fields) -> Iterator[str]:
    """The message types a rosbags field list names, inside arrays and sequences too."""
    for _, (node_type, detail) in fields:
        while node_type in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            (node_type, detail), _ = detail
        if node_type == Nodetype.NAME:
            yield detail


class BagRecorder:
    """One open bag: `write()` each message as it arrives; `close()` or `abort()` at the end."""

    def __init__(self, directory: pathlib.Path, file_stem: str, topics: Sequence[RecordedTopic], typestore,
                 max_messages: int | None = None) -> None:
        self.topics = list(topics)
        self.counts = [0] * len(self.topics)
        self.total = 0
        self.metadata: dict[str, str] = {}  # the caller's description of the recording, kept in the file
        self._max_messages = max_messages
        self._writer = AnnotatedBagWriter(directory, file_stem=file_stem)
        self._writer.open()
        try:
            self._connections = [
                self._writer.add_connection(topic.name, topic.msgtype, typestore=typestore,
                                            offered_qos_profiles=list(topic.offered_qos))
                for topic in self.topics]
        except BaseException:
            self._writer.abort()
            raise

    @property
    def full(self) -> bool:
        """Whether `max_messages` have been written (later messages are not)."""
        return self._max_messages is not None and self.total >= self._max_messages

    def write(self, index: int, log_time_ns: int, data: bytes) -> None:
        """Write `data` (CDR, as received) of `topics[index]` at `log_time_ns`, unless full."""
        if self.full:
            return
        self._writer.write(self._connections[index], log_time_ns, data)
        self.counts[index] += 1
        self.total += 1

    def close(self) -> None:
        """Finish the file (summary, index, metadata.yaml); `metadata` becomes an MCAP metadata record."""
        if self.metadata:
            self._writer.storage.add_metadata(RECORDING_METADATA, dict(self.metadata))
        self._writer.close()

    def abort(self) -> None:
        self._writer.abort()


@contextlib.contextmanager
def bag_recording(output: pathlib.Path, topics: Sequence[RecordedTopic], typestore,
                  max_messages: int | None = None) -> Iterator[BagRecorder]:
    """A BagRecorder writing into a temporary directory beside `output`. When the block ends the
    recorder is closed and the directory renamed to `output`; when nothing was written
    NothingRecorded is raised and nothing is kept, as after an exception."""
    output = pathlib.Path(output)
    with directory_written_atomically(output) as partial:
        recorder = BagRecorder(partial, output.name, topics, typestore, max_messages)
        try:
            yield recorder
        except BaseException:
            recorder.abort()
            raise
        recorder.close()
        if recorder.total == 0:
            raise NothingRecorded  # leaving the block by an exception removes the directory


def summary_line(output: pathlib.Path, topics: Sequence[RecordedTopic], counts: Sequence[int], elapsed_s: float,
                 stopped_by: str) -> str:
    """'N messages in T s into OUTPUT (/a A, /b B); stopped by REASON'."""
    per_topic = ", ".join(f"{topic.name} {count}" for topic, count in zip(topics, counts, strict=True))
    return f"{sum(counts)} messages in {elapsed_s:.1f} s into {output} ({per_topic}); stopped by {stopped_by}"
