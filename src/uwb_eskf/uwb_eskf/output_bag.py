"""Write the estimate and the filter's innovations as a ROS 2 bag (MCAP) `ros2 bag play` accepts.

Messages are built and serialised by rosbags (≈10 µs each, ≈0.2 s for a flight).
"""

from __future__ import annotations

import pathlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from uwb_common.core.time_stamps import split_seconds
from uwb_common.ros.paths import resolve_path
from uwb_eskf.annotated_bag import AnnotatedBagWriter
from uwb_eskf.core.eskf import quaternion_to_matrix
from uwb_eskf.core.records import Innovation

INNOVATION_TYPE = "uwb_tdoa_msgs/msg/TdoaInnovation"
ODOMETRY_TYPE = "nav_msgs/msg/Odometry"
# Rows/columns of (δp, δθ) in the 15-state error covariance: the pose covariance.
_POSE_STATES = np.ix_([0, 1, 2, 6, 7, 8], [0, 1, 2, 6, 7, 8])


def uwb_tdoa_msgs_definition(name: str) -> str:
    """The installed .msg text of uwb_tdoa_msgs/msg/<name>."""
    return resolve_path(f"package://uwb_tdoa_msgs/msg/{name}.msg").read_text()


def estimate_typestore():
    """Jazzy types plus the project's TdoaInnovation, from its installed definition."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    typestore.register(get_types_from_msg(uwb_tdoa_msgs_definition("TdoaInnovation"), INNOVATION_TYPE))
    return typestore


@dataclass(frozen=True)
class RunDescription:
    """What the estimate bag says about the run that made it, beside its messages."""

    metadata: dict[str, dict[str, str]]  # MCAP metadata records by name
    attachments: tuple[tuple[str, str, bytes], ...]  # (file name, media type, content)


def write_estimate_bag(path: pathlib.Path, trajectory, innovations: Sequence[Innovation], frame_id: str,
                       child_frame_id: str, estimate_topic: str, innovation_topic: str,
                       description: RunDescription | None = None) -> None:
    typestore = estimate_typestore()
    messages = _MessageBuilder(typestore, frame_id, child_frame_id)
    records = [(time_s, ODOMETRY_TYPE, messages.odometry(time_s, state, covariance, rate))
               for time_s, state, covariance, rate in zip(trajectory.time_s.tolist(), trajectory.state,
                                                          trajectory.covariance, trajectory.rate_rad_s, strict=True)]
    records.extend((innovation.time_s, INNOVATION_TYPE, messages.innovation(innovation)) for innovation in innovations)
    records.sort(key=lambda record: record[0])
    with AnnotatedBagWriter(path) as writer:
        connections = {ODOMETRY_TYPE: writer.add_connection(estimate_topic, ODOMETRY_TYPE, typestore=typestore),
                       INNOVATION_TYPE: writer.add_connection(innovation_topic, INNOVATION_TYPE, typestore=typestore)}
        for time_s, msgtype, message in records:
            writer.write(connections[msgtype], round(time_s * 1e9), typestore.serialize_cdr(message, msgtype))
        if description is not None:
            for name, values in description.metadata.items():
                writer.storage.add_metadata(name, values)
            for name, media_type, data in description.attachments:
                writer.storage.add_attachment(name, media_type, data)


def stamped_header(types, time_s: float, frame_id: str):
    """A std_msgs/Header (rosbags message of `types`) stamped `time_s` seconds."""
    seconds, nanoseconds = split_seconds(time_s)
    stamp = types["builtin_interfaces/msg/Time"](sec=seconds, nanosec=nanoseconds)
    return types["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)


class _MessageBuilder:
    """rosbags message objects of the output topics."""

    def __init__(self, typestore, frame_id: str, child_frame_id: str) -> None:
        self._types = typestore.types
        self._frame_id, self._child_frame_id = frame_id, child_frame_id

    def _header(self, time_s: float):
        return stamped_header(self._types, time_s, self._frame_id)

    def innovation(self, innovation: Innovation):
        return self._types[INNOVATION_TYPE](
            header=self._header(innovation.time_s), anchor_a=innovation.anchor_a, anchor_b=innovation.anchor_b,
            innovation=innovation.innovation_m, innovation_variance=innovation.innovation_variance_m2,
            mahalanobis_distance=innovation.mahalanobis_distance, accepted=bool(innovation.accepted),
        )

    def odometry(self, time_s: float, state: np.ndarray, covariance: np.ndarray, rate_rad_s: np.ndarray):
        """Pose in the map frame with the covariance of (δp, δθ), the attitude error rotated
        from the body into the map frame (δθ is local: q_true = q ⊗ Exp(δθ)); twist in the
        body (child) frame, as nav_msgs/Odometry defines it, with the body-frame velocity
        covariance and the gyro bias covariance for the rate."""
        types = self._types
        vector, point = types["geometry_msgs/msg/Vector3"], types["geometry_msgs/msg/Point"]
        p, v, q = state[0:3], state[3:6], state[6:10]
        rotation = np.array(quaternion_to_matrix(*q)).reshape(3, 3)
        to_map = np.eye(6)
        to_map[3:, 3:] = rotation
        pose_covariance = to_map @ covariance[_POSE_STATES] @ to_map.T
        twist_covariance = np.zeros((6, 6))
        twist_covariance[:3, :3] = rotation.T @ covariance[3:6, 3:6] @ rotation
        twist_covariance[3:, 3:] = covariance[12:15, 12:15]
        body_velocity = rotation.T @ v
        pose = types["geometry_msgs/msg/Pose"](
            position=point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
            orientation=types["geometry_msgs/msg/Quaternion"](x=float(q[1]), y=float(q[2]), z=float(q[3]),
                                                              w=float(q[0])),
        )
        twist = types["geometry_msgs/msg/Twist"](
            linear=vector(x=float(body_velocity[0]), y=float(body_velocity[1]), z=float(body_velocity[2])),
            angular=vector(x=float(rate_rad_s[0]), y=float(rate_rad_s[1]), z=float(rate_rad_s[2])),
        )
        return types[ODOMETRY_TYPE](
            header=self._header(time_s), child_frame_id=self._child_frame_id,
            pose=types["geometry_msgs/msg/PoseWithCovariance"](
                pose=pose, covariance=pose_covariance.reshape(-1)),
            twist=types["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=twist_covariance.reshape(-1)),
        )
