"""The node's hot-path messages in their serialised (CDR) form: IMU and TDOA in, odometry out.

rclpy turns every received sensor_msgs/Imu into a Python object with three numpy covariance
arrays, and every published Odometry back from one: at 1 kHz in and 2 × 420 Hz out that
costs more of a core than the filter itself (measured: ~6% for the IMU alone here, three
times that on a Pi 4). So eskf_node subscribes to `imu` and `tdoa` with `raw=True` and reads
only the fields it uses, and publishes `odometry` and `pose` as bytes written into a
template: fixed offsets after the header's variable-length frame_id (CDR aligns each field
to its size, counted from the end of the 4-byte encapsulation header). Input that is not
little-endian plain CDR goes through rclpy's own deserialisation. `test_eskf_wire_format`
checks every reader and writer against rclpy's serialisation on random messages.
"""

from __future__ import annotations

import struct

import numpy as np
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Imu
from std_msgs.msg import Header

from uwb_tdoa_msgs.msg import Tdoa

_CDR_LE = b"\x00\x01"
_STAMP = struct.Struct("<iI")  # builtin_interfaces/Time: sec, nanosec
_LENGTH = struct.Struct("<I")
_VECTOR = struct.Struct("<3d")
_PAIR = struct.Struct("<BB")
_TWO_DOUBLES = struct.Struct("<2d")
_ENCAPSULATION = 4  # bytes before the message; CDR alignment counts from here
_FRAME_ID_LENGTH_AT = _ENCAPSULATION + _STAMP.size
# sensor_msgs/Imu after its header: orientation (4 d), its covariance (9 d), angular_velocity
# (3 d), its covariance (9 d), linear_acceleration (3 d).
_IMU_ANGULAR_VELOCITY_AT = 8 * (4 + 9)
_IMU_LINEAR_ACCELERATION_AT = 8 * (4 + 9 + 3 + 9)


def _after_header(data: bytes) -> int:
    """Offset of the first field after std_msgs/Header (past frame_id's characters and NUL)."""
    return _FRAME_ID_LENGTH_AT + _LENGTH.size + _LENGTH.unpack_from(data, _FRAME_ID_LENGTH_AT)[0]


def _aligned(offset: int, size: int) -> int:
    return offset + (-(offset - _ENCAPSULATION)) % size


def _stamp_s(data: bytes) -> float:
    seconds, nanoseconds = _STAMP.unpack_from(data, _ENCAPSULATION)
    return seconds + nanoseconds * 1e-9


def imu_fields(data: bytes) -> tuple[int, int, tuple[float, float, float], tuple[float, float, float]]:
    """(stamp sec, stamp nanosec, linear_acceleration, angular_velocity) of a serialised
    sensor_msgs/Imu (the stamp as integers, so an output can carry it exactly)."""
    if data[:2] != _CDR_LE:
        message = deserialize_message(data, Imu)
        stamp, a, w = message.header.stamp, message.linear_acceleration, message.angular_velocity
        return stamp.sec, stamp.nanosec, (a.x, a.y, a.z), (w.x, w.y, w.z)
    body = _aligned(_after_header(data), 8)
    return (*_STAMP.unpack_from(data, _ENCAPSULATION), _VECTOR.unpack_from(data, body + _IMU_LINEAR_ACCELERATION_AT),
            _VECTOR.unpack_from(data, body + _IMU_ANGULAR_VELOCITY_AT))


def tdoa_fields(data: bytes) -> tuple[float, int, int, float, float]:
    """(stamp s, anchor_a, anchor_b, distance_diff m, variance m²) of a serialised uwb_tdoa_msgs/Tdoa."""
    if data[:2] != _CDR_LE:
        message = deserialize_message(data, Tdoa)
        stamp = message.header.stamp
        return (stamp.sec + stamp.nanosec * 1e-9, message.anchor_a, message.anchor_b, message.distance_diff,
                message.variance)
    anchors_at = _after_header(data)
    anchor_a, anchor_b = _PAIR.unpack_from(data, anchors_at)
    distance_diff, variance = _TWO_DOUBLES.unpack_from(data, _aligned(anchors_at + 2, 8))
    return _stamp_s(data), anchor_a, anchor_b, distance_diff, variance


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
        child_at = _aligned(_after_header(self._odometry), 4)
        odometry_doubles_at = _aligned(child_at + _LENGTH.size + _LENGTH.unpack_from(self._odometry, child_at)[0], 8)
        self._odometry_doubles = np.frombuffer(self._odometry, "<f8", self._ODOMETRY_DOUBLES, odometry_doubles_at)
        self._pose_doubles = np.frombuffer(self._pose, "<f8", self._POSE_DOUBLES,
                                           _aligned(_after_header(self._pose), 8))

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
        _STAMP.pack_into(self._odometry, _ENCAPSULATION, seconds, nanoseconds)
        _STAMP.pack_into(self._pose, _ENCAPSULATION, seconds, nanoseconds)
        return bytes(self._odometry), bytes(self._pose)
