"""Write the estimate and the filter's innovations as a ROS 2 bag (MCAP) `ros2 bag play` accepts.

Messages are serialised in bulk (`uwb_bag.columns`): every field written as a column into
copies of one message serialised by rosbags, the same bytes rosbags writes message by message.
"""

from __future__ import annotations

import pathlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from uwb_bag.annotated_writer import AnnotatedBagWriter
from uwb_bag.columns import bulk_serialised
from uwb_bag.typestore import INNOVATION_TYPE, project_typestore, stamped_header
from uwb_common.core.time_stamps import split_seconds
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
    serialised = {ODOMETRY_TYPE: _odometry_messages(typestore, trajectory, frame_id, child_frame_id),
                  INNOVATION_TYPE: _innovation_messages(typestore, innovations, frame_id)}
    arrivals_ns = np.concatenate([np.asarray(trajectory.arrival_ns, dtype=np.int64),
                                  np.asarray(innovation_arrivals_ns, dtype=np.int64)])
    messages = [*((ODOMETRY_TYPE, row) for row in serialised[ODOMETRY_TYPE]),
                *((INNOVATION_TYPE, row) for row in serialised[INNOVATION_TYPE])]
    with AnnotatedBagWriter(path, file_stem) as writer:
        connections = {ODOMETRY_TYPE: writer.add_connection(estimate_topic, ODOMETRY_TYPE, typestore=typestore),
                       INNOVATION_TYPE: writer.add_connection(innovation_topic, INNOVATION_TYPE, typestore=typestore)}
        for index in np.argsort(arrivals_ns, kind="stable").tolist():  # the odometry first at equal times
            msgtype, data = messages[index]
            writer.write(connections[msgtype], int(arrivals_ns[index]), data)
        if description is not None:
            for name, values in description.metadata.items():
                writer.storage.add_metadata(name, values)
            for name, media_type, data in description.attachments:
                writer.storage.add_attachment(name, media_type, data)


def _stamp_columns(times_s) -> dict[str, list[int]]:
    seconds, nanoseconds = zip(*map(split_seconds, times_s), strict=True) if len(times_s) else ((), ())
    return {"header.stamp.sec": seconds, "header.stamp.nanosec": nanoseconds}


def _serialised(typestore, template, msgtype: str, columns: dict) -> list[bytes]:
    """The messages of `columns` (one row each), serialised in bulk on `template`'s layout."""
    if not len(columns["header.stamp.sec"]):
        return []
    rows = bulk_serialised(bytes(typestore.serialize_cdr(template, msgtype)), typestore.fielddefs, msgtype,
                           columns, cdr=True)
    return [row.tobytes() for row in rows]


def _odometry_messages(typestore, trajectory, frame_id: str, child_frame_id: str) -> list[bytes]:
    """nav_msgs/Odometry in the frames it defines (`odometry_covariances`), serialised."""
    covariances = [odometry_covariances(state[6:10], state[3:6], covariance)
                   for state, covariance in zip(trajectory.state, trajectory.covariance, strict=True)]
    state = np.asarray(trajectory.state).reshape(-1, 16)
    body_velocity = np.array([c.body_velocity_m_s for c in covariances]).reshape(-1, 3)
    rate = np.asarray(trajectory.rate_rad_s).reshape(-1, 3)
    columns = {
        **_stamp_columns(trajectory.time_s.tolist()),
        **{f"pose.pose.position.{axis}": state[:, k] for k, axis in enumerate("xyz")},
        **{f"pose.pose.orientation.{axis}": state[:, 6 + k] for k, axis in enumerate("wxyz")},
        "pose.covariance": np.array([c.pose for c in covariances]).reshape(-1, 36),
        **{f"twist.twist.linear.{axis}": body_velocity[:, k] for k, axis in enumerate("xyz")},
        **{f"twist.twist.angular.{axis}": rate[:, k] for k, axis in enumerate("xyz")},
        "twist.covariance": np.array([c.twist for c in covariances]).reshape(-1, 36),
    }
    types = typestore.types
    template = types[ODOMETRY_TYPE](
        header=stamped_header(types, 0.0, frame_id), child_frame_id=child_frame_id,
        pose=types["geometry_msgs/msg/PoseWithCovariance"](pose=types["geometry_msgs/msg/Pose"](
            position=types["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
            orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)),
            covariance=np.zeros(36)),
        twist=types["geometry_msgs/msg/TwistWithCovariance"](twist=types["geometry_msgs/msg/Twist"](
            linear=types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
            angular=types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)), covariance=np.zeros(36)))
    return _serialised(typestore, template, ODOMETRY_TYPE, columns)


def _innovation_messages(typestore, innovations: Sequence[Innovation], frame_id: str) -> list[bytes]:
    """uwb_tdoa_msgs/TdoaInnovation of every update, serialised."""
    columns = {
        **_stamp_columns([innovation.time_s for innovation in innovations]),
        "anchor_a": [innovation.anchor_a for innovation in innovations],
        "anchor_b": [innovation.anchor_b for innovation in innovations],
        "innovation": [innovation.innovation_m for innovation in innovations],
        "innovation_variance": [innovation.innovation_variance_m2 for innovation in innovations],
        "mahalanobis_distance": [innovation.mahalanobis_distance for innovation in innovations],
        "accepted": [bool(innovation.accepted) for innovation in innovations],
        "weight": [float(innovation.weight) for innovation in innovations],
    }
    template = typestore.types[INNOVATION_TYPE](
        header=stamped_header(typestore.types, 0.0, frame_id), anchor_a=0, anchor_b=0, innovation=0.0,
        innovation_variance=0.0, mahalanobis_distance=0.0, accepted=False, weight=0.0)
    return _serialised(typestore, template, INNOVATION_TYPE, columns)
