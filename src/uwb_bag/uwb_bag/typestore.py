"""rosbags types of the project: ROS 2 Jazzy plus uwb_tdoa_msgs, from its installed definitions."""

from __future__ import annotations

import functools

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from uwb_common.core.time_stamps import split_seconds
from uwb_common.ros.paths import resolve_path

TDOA_TYPE = "uwb_tdoa_msgs/msg/Tdoa"
INNOVATION_TYPE = "uwb_tdoa_msgs/msg/TdoaInnovation"


def uwb_tdoa_msgs_definition(name: str) -> str:
    """The installed .msg text of uwb_tdoa_msgs/msg/<name>."""
    return resolve_path(f"package://uwb_tdoa_msgs/msg/{name}.msg").read_text()


@functools.cache
def _project_types() -> dict:
    types = {}
    for msgtype in (TDOA_TYPE, INNOVATION_TYPE):
        types.update(get_types_from_msg(uwb_tdoa_msgs_definition(msgtype.rsplit("/", 1)[1]), msgtype))
    return types


def project_typestore():
    """A new Jazzy typestore with the project's messages registered (callers may add more)."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    typestore.register(_project_types())
    return typestore


def stamped_header(types, time_s: float, frame_id: str):
    """A std_msgs/Header (rosbags message of `types`) stamped `time_s` seconds."""
    seconds, nanoseconds = split_seconds(time_s)
    stamp = types["builtin_interfaces/msg/Time"](sec=seconds, nanosec=nanoseconds)
    return types["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)
