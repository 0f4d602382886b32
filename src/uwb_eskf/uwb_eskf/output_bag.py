"""Write the estimate and the filter's innovations as a ROS 2 bag (MCAP) `ros2 bag play` accepts.

Messages are packed straight into CDR with `struct`: building and serialising rosbags
message objects costs more than the filter for a 20k-innovation flight. The layouts are
fixed once the frame ids are known; tests read every topic back with rosbags.
"""

from __future__ import annotations

import math
import pathlib
import struct
from collections.abc import Sequence

import numpy as np
from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from uwb_common.core.errors import ConfigurationError
from uwb_eskf.core.eskf import quaternion_to_matrix
from uwb_eskf.core.estimator import Innovation

INNOVATION_TYPE = "uwb_tdoa_msgs/msg/TdoaInnovation"
ODOMETRY_TYPE = "nav_msgs/msg/Odometry"
_CDR_LITTLE_ENDIAN = b"\x00\x01\x00\x00"
_STAMP = struct.Struct("<iI")


def uwb_tdoa_msgs_definition(name: str) -> str:
    """The installed .msg text of uwb_tdoa_msgs/msg/<name>."""
    try:
        share = pathlib.Path(get_package_share_directory("uwb_tdoa_msgs"))
    except PackageNotFoundError:
        raise ConfigurationError("package uwb_tdoa_msgs is not installed (source the workspace)") from None
    return (share / "msg" / f"{name}.msg").read_text()


def estimate_typestore():
    """Jazzy types plus the project's TdoaInnovation, from its installed definition."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    typestore.register(get_types_from_msg(uwb_tdoa_msgs_definition("TdoaInnovation"), INNOVATION_TYPE))
    return typestore


def write_estimate_bag(path: pathlib.Path, trajectory, innovations: Sequence[Innovation], frame_id: str,
                       child_frame_id: str, estimate_topic: str, innovation_topic: str) -> None:
    typestore = estimate_typestore()
    records = [(time_s, 0, _odometry_cdr(time_s, state, covariance, rate, frame_id, child_frame_id))
               for time_s, state, covariance, rate in zip(trajectory.time_s.tolist(), trajectory.state,
                                                          trajectory.covariance, trajectory.rate_rad_s, strict=True)]
    records.extend((innovation.time_s, 1, _innovation_cdr(innovation, frame_id)) for innovation in innovations)
    records.sort(key=lambda record: record[0])
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = (writer.add_connection(estimate_topic, ODOMETRY_TYPE, typestore=typestore),
                       writer.add_connection(innovation_topic, INNOVATION_TYPE, typestore=typestore))
        for time_s, topic, data in records:
            writer.write(connections[topic], round(time_s * 1e9), data)


def _stamp_cdr(time_s: float) -> bytes:
    seconds = math.floor(time_s)
    return _STAMP.pack(seconds, min(round((time_s - seconds) * 1e9), 999_999_999))


def _string_cdr(text: str, offset: int) -> tuple[bytes, int]:
    """A CDR string at `offset` (relative to the data start), with its alignment padding."""
    encoded = text.encode() + b"\x00"
    padding = b"\x00" * ((-offset) % 4)
    data = padding + struct.pack("<I", len(encoded)) + encoded
    return data, offset + len(data)


def _padding(offset: int, size: int) -> bytes:
    return b"\x00" * ((-offset) % size)


_layout_cache: dict[tuple, bytes] = {}


def _after_stamp(kind: str, frame_id: str, child_frame_id: str = "") -> bytes:
    """Bytes between the stamp and the first float64 field: constant for given frame ids."""
    key = (kind, frame_id, child_frame_id)
    if key not in _layout_cache:
        data, offset = _string_cdr(frame_id, _STAMP.size)
        if kind == "odometry":
            child, offset = _string_cdr(child_frame_id, offset)
            data += child + _padding(offset, 8)
        _layout_cache[key] = data
    return _layout_cache[key]


def _innovation_cdr(innovation: Innovation, frame_id: str) -> bytes:
    middle = _after_stamp("innovation", frame_id)
    offset = _STAMP.size + len(middle) + 2
    distance = abs(innovation.innovation_m) / math.sqrt(innovation.innovation_variance_m2)
    return b"".join((_CDR_LITTLE_ENDIAN, _stamp_cdr(innovation.time_s), middle,
                     struct.pack("<BB", innovation.anchor_a, innovation.anchor_b), _padding(offset, 8),
                     struct.pack("<ddd?", innovation.innovation_m, innovation.innovation_variance_m2, distance,
                                 innovation.accepted)))


def _odometry_cdr(time_s: float, state: np.ndarray, covariance: np.ndarray, rate_rad_s: np.ndarray,
                  frame_id: str, child_frame_id: str) -> bytes:
    """Pose in `frame_id` with the covariance of (δp, δθ); twist in the body (child) frame,
    as nav_msgs/Odometry defines it, with the body-frame velocity covariance and the gyro
    bias covariance for the rate."""
    p, v, q = state[0:3], state[3:6], state[6:10]
    rotation = np.array(quaternion_to_matrix(*q)).reshape(3, 3)
    pose_index = np.array([0, 1, 2, 6, 7, 8])
    pose_covariance = covariance[np.ix_(pose_index, pose_index)]
    twist_covariance = np.zeros((6, 6))
    twist_covariance[:3, :3] = rotation.T @ covariance[3:6, 3:6] @ rotation
    twist_covariance[3:, 3:] = covariance[12:15, 12:15]
    doubles = np.concatenate((p, q[1:4], q[0:1], pose_covariance.reshape(-1), rotation.T @ v, rate_rad_s,
                              twist_covariance.reshape(-1)))
    return b"".join((_CDR_LITTLE_ENDIAN, _stamp_cdr(time_s), _after_stamp("odometry", frame_id, child_frame_id),
                     doubles.astype("<f8").tobytes()))
