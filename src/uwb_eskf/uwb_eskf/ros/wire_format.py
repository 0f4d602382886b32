"""The node's hot-path messages in their serialised (CDR) form: IMU and TDOA in, odometry,
pose and innovations out.

rclpy turns every received sensor_msgs/Imu into a Python object with three numpy covariance
arrays, and every published Odometry back from one: at 1 kHz in and 2 × 420 Hz out that
costs more of a core than the filter itself (measured: ~6% for the IMU alone here, three
times that on a Pi 4; an innovation took 8-10 µs of CPU to publish as a message object, 5-6 µs
as bytes, 2026-12-25). So eskf_node subscribes to `imu`
and `tdoa` with `raw=True` and reads only the fields it uses, and publishes its outputs as
bytes written into a template. Where each field lies comes from the type's definition
(`uwb_bag.columns.FieldLayout`, which reads and writes bags in bulk the same way), worked out
once per length of the header's frame_id. Input that is not little-endian plain CDR goes
through rclpy's own deserialisation. `test_eskf_wire_format` checks every reader and writer
against rclpy's serialisation on random messages.
"""

from __future__ import annotations

import functools
import struct
from collections.abc import Sequence

import numpy as np
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Imu
from std_msgs.msg import Header

from uwb_bag.columns import CDR_LITTLE_ENDIAN, FieldLayout
from uwb_bag.typestore import INNOVATION_TYPE, TDOA_TYPE, project_typestore
from uwb_common.core.time_stamps import split_seconds
from uwb_eskf.core.records import Innovation
from uwb_tdoa_msgs.msg import Tdoa, TdoaInnovation

_CDR_LE = bytes(CDR_LITTLE_ENDIAN)
_STAMP = struct.Struct("<iI")  # builtin_interfaces/Time: sec, nanosec
_FRAME_ID_LENGTH = struct.Struct("<I")
_FRAME_ID_LENGTH_AT = 4 + _STAMP.size  # after the encapsulation header and the stamp


@functools.cache
def _fielddefs():
    return project_typestore().fielddefs


def _layout(msgtype: str, data: bytes | bytearray) -> FieldLayout:
    return FieldLayout(_fielddefs(), msgtype, np.frombuffer(data, dtype=np.uint8), cdr=True)


class _FieldReader:
    """Runs of fields of a type whose one string is its header's frame_id, read from CDR bytes:
    each (first field's path, struct format of the run) at the offset the definition gives for
    the message's frame_id length."""

    def __init__(self, msgtype: str, runs: Sequence[tuple[str, str]]) -> None:
        self._msgtype = msgtype
        self._runs = [(path, struct.Struct("<" + fmt)) for path, fmt in runs]
        self._by_frame_id_length: dict[int, list[tuple[int, struct.Struct]]] = {}

    def read(self, data: bytes) -> list[tuple]:
        length = _FRAME_ID_LENGTH.unpack_from(data, _FRAME_ID_LENGTH_AT)[0]
        runs = self._by_frame_id_length.get(length)
        if runs is None:
            offsets = _layout(self._msgtype, data).offsets
            runs = self._by_frame_id_length[length] = [(offsets[path][0], run) for path, run in self._runs]
        return [run.unpack_from(data, offset) for offset, run in runs]


_IMU = _FieldReader("sensor_msgs/msg/Imu", [("header.stamp.sec", "iI"), ("linear_acceleration.x", "3d"),
                                            ("angular_velocity.x", "3d")])
_TDOA = _FieldReader(TDOA_TYPE, [("header.stamp.sec", "iI"), ("anchor_a", "B"), ("anchor_b", "B"),
                                 ("distance_diff", "d"), ("variance", "d")])


def imu_fields(data: bytes) -> tuple[int, int, tuple[float, float, float], tuple[float, float, float]]:
    """(stamp sec, stamp nanosec, linear_acceleration, angular_velocity) of a serialised
    sensor_msgs/Imu (the stamp as integers, so an output can carry it exactly)."""
    if data[:2] != _CDR_LE:
        message = deserialize_message(data, Imu)
        stamp, a, w = message.header.stamp, message.linear_acceleration, message.angular_velocity
        return stamp.sec, stamp.nanosec, (a.x, a.y, a.z), (w.x, w.y, w.z)
    (seconds, nanoseconds), accel, gyro = _IMU.read(data)
    return seconds, nanoseconds, accel, gyro


def tdoa_fields(data: bytes) -> tuple[float, int, int, float, float]:
    """(stamp s, anchor_a, anchor_b, distance_diff m, variance m²) of a serialised uwb_tdoa_msgs/Tdoa."""
    if data[:2] != _CDR_LE:
        message = deserialize_message(data, Tdoa)
        stamp = message.header.stamp
        return (stamp.sec + stamp.nanosec * 1e-9, message.anchor_a, message.anchor_b, message.distance_diff,
                message.variance)
    (seconds, nanoseconds), (anchor_a,), (anchor_b,), (distance_diff,), (variance,) = _TDOA.read(data)
    return seconds + nanoseconds * 1e-9, anchor_a, anchor_b, distance_diff, variance


def _doubles(layout: FieldLayout, first: str, last: str, count: int, template: bytearray) -> np.ndarray:
    """The `count` doubles from field `first` to array field `last` of `template`, in place."""
    start, end = layout.offsets[first][0], layout.offsets[last][0] + 8 * layout.offsets[last][2]
    if end - start != 8 * count:
        raise ValueError(f"{first} … {last} are not {count} consecutive doubles")
    return np.frombuffer(template, "<f8", count, start)


class OdometryWriter:
    """nav_msgs/Odometry and geometry_msgs/PoseWithCovarianceStamped as CDR, for fixed frame
    ids: rclpy serialises a template once, each output overwrites the stamp and the doubles."""

    # Doubles of Odometry after child_frame_id: position 3, orientation (x, y, z, w) 4, pose
    # covariance 36, linear 3, angular 3, twist covariance 36; the stamped pose is the first 43.
    _POSE_DOUBLES = 3 + 4 + 36
    _ODOMETRY_DOUBLES = _POSE_DOUBLES + 3 + 3 + 36

    def __init__(self, frame_id: str, child_frame_id: str) -> None:
        header = Header(frame_id=frame_id)
        self._odometry = bytearray(serialize_message(Odometry(header=header, child_frame_id=child_frame_id)))
        self._pose = bytearray(serialize_message(PoseWithCovarianceStamped(header=header)))
        odometry = _layout("nav_msgs/msg/Odometry", self._odometry)
        pose = _layout("geometry_msgs/msg/PoseWithCovarianceStamped", self._pose)
        self._odometry_stamp_at = odometry.offsets["header.stamp.sec"][0]
        self._pose_stamp_at = pose.offsets["header.stamp.sec"][0]
        self._odometry_doubles = _doubles(odometry, "pose.pose.position.x", "twist.covariance",
                                          self._ODOMETRY_DOUBLES, self._odometry)
        self._pose_doubles = _doubles(pose, "pose.pose.position.x", "pose.covariance", self._POSE_DOUBLES,
                                      self._pose)

    def write(self, seconds: int, nanoseconds: int, position, quaternion_xyzw, pose_covariance: np.ndarray,
              linear, angular, twist_covariance: np.ndarray) -> tuple[bytes, bytes]:
        """(Odometry, PoseWithCovarianceStamped) bytes; covariances (6, 6) row-major."""
        doubles = self._odometry_doubles
        doubles[0:3] = position
        doubles[3:7] = quaternion_xyzw
        doubles[7:43] = pose_covariance.reshape(-1)
        doubles[43:46] = linear
        doubles[46:49] = angular
        doubles[49:85] = twist_covariance.reshape(-1)
        self._pose_doubles[:] = doubles[:self._POSE_DOUBLES]
        _STAMP.pack_into(self._odometry, self._odometry_stamp_at, seconds, nanoseconds)
        _STAMP.pack_into(self._pose, self._pose_stamp_at, seconds, nanoseconds)
        return bytes(self._odometry), bytes(self._pose)


class InnovationWriter:
    """uwb_tdoa_msgs/TdoaInnovation as CDR, for a fixed frame id: each update overwrites the
    stamp and the fields of a template rclpy serialised once."""

    _FIELDS = (("anchor_a", "B"), ("anchor_b", "B"), ("innovation", "d"), ("innovation_variance", "d"),
               ("mahalanobis_distance", "d"), ("accepted", "?"), ("weight", "d"))

    def __init__(self, frame_id: str) -> None:
        self._message = bytearray(serialize_message(TdoaInnovation(header=Header(frame_id=frame_id))))
        offsets = _layout(INNOVATION_TYPE, self._message).offsets
        self._stamp_at = offsets["header.stamp.sec"][0]
        self._fields = [(offsets[name][0], struct.Struct("<" + fmt)) for name, fmt in self._FIELDS]

    def write(self, innovation: Innovation) -> bytes:
        message = self._message
        _STAMP.pack_into(message, self._stamp_at, *split_seconds(innovation.time_s))
        values = (innovation.anchor_a, innovation.anchor_b, innovation.innovation_m,
                  innovation.innovation_variance_m2, innovation.mahalanobis_distance, innovation.accepted,
                  float(innovation.weight))
        for (offset, field), value in zip(self._fields, values, strict=True):
            field.pack_into(message, offset, value)
        return bytes(message)
