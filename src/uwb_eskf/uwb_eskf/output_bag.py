"""Write the estimate and the filter's innovations as a ROS 2 bag (MCAP) `ros2 bag play` accepts.

Messages are built and serialised by rosbags (≈10 µs each, ≈0.2 s for a flight).
"""

from __future__ import annotations

import pathlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from uwb_bag.annotated_writer import AnnotatedBagWriter
from uwb_bag.typestore import INNOVATION_TYPE, project_typestore, stamped_header
from uwb_eskf.core.odometry import odometry_covariances
from uwb_eskf.core.records import Innovation

ODOMETRY_TYPE = "nav_msgs/msg/Odometry"


@dataclass(frozen=True)
class RunDescription:
    """What the estimate bag says about the run that made it, beside its messages."""

    metadata: dict[str, dict[str, str]]  # MCAP metadata records by name
    attachments: tuple[tuple[str, str, bytes], ...]  # (file name, media type, content)


def write_estimate_bag(path: pathlib.Path, trajectory, innovations: Sequence[Innovation],
                       innovation_arrivals_ns: np.ndarray, frame_id: str, child_frame_id: str, estimate_topic: str,
                       innovation_topic: str, description: RunDescription | None = None,
                       file_stem: str | None = None) -> None:
    """Every message is logged at the arrival time (ns) of the input it followed
    (`trajectory.arrival_ns`, `innovation_arrivals_ns`) and stamped with the data's time, as
    the live node would have published it: a clock reset in the input stays in the stamps.
    `file_stem` names the .mcap (default: the directory's name; a bag written under a
    temporary name and renamed when complete gives its final name)."""
    typestore = project_typestore()
    messages = _MessageBuilder(typestore, frame_id, child_frame_id)
    records = [(arrival_ns, ODOMETRY_TYPE, messages.odometry(time_s, state, covariance, rate))
               for arrival_ns, time_s, state, covariance, rate in zip(
                   trajectory.arrival_ns.tolist(), trajectory.time_s.tolist(), trajectory.state,
                   trajectory.covariance, trajectory.rate_rad_s, strict=True)]
    records.extend((arrival_ns, INNOVATION_TYPE, messages.innovation(innovation))
                   for arrival_ns, innovation in zip(innovation_arrivals_ns.tolist(), innovations, strict=True))
    records.sort(key=lambda record: record[0])
    with AnnotatedBagWriter(path, file_stem) as writer:
        connections = {ODOMETRY_TYPE: writer.add_connection(estimate_topic, ODOMETRY_TYPE, typestore=typestore),
                       INNOVATION_TYPE: writer.add_connection(innovation_topic, INNOVATION_TYPE, typestore=typestore)}
        for arrival_ns, msgtype, message in records:
            writer.write(connections[msgtype], arrival_ns, typestore.serialize_cdr(message, msgtype))
        if description is not None:
            for name, values in description.metadata.items():
                writer.storage.add_metadata(name, values)
            for name, media_type, data in description.attachments:
                writer.storage.add_attachment(name, media_type, data)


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
            weight=float(innovation.weight),
        )

    def odometry(self, time_s: float, state: np.ndarray, covariance: np.ndarray, rate_rad_s: np.ndarray):
        """nav_msgs/Odometry in the frames it defines (`odometry_covariances`)."""
        types = self._types
        vector, point = types["geometry_msgs/msg/Vector3"], types["geometry_msgs/msg/Point"]
        p, v, q = state[0:3], state[3:6], state[6:10]
        pose_covariance, twist_covariance, body_velocity = odometry_covariances(q, v, covariance)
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
