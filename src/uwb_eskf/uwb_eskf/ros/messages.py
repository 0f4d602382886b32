"""The estimator's outputs as ROS messages, built into preallocated objects (420 Hz)."""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseWithCovarianceStamped, TransformStamped
from nav_msgs.msg import Odometry
from std_msgs.msg import Header

from uwb_common.core.time_stamps import split_seconds
from uwb_eskf.core.odometry import odometry_covariances
from uwb_eskf.core.records import Innovation
from uwb_eskf.core.runner import EstimateOutput
from uwb_tdoa_msgs.msg import TdoaInnovation


def stamp_seconds(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def to_stamp(time_s: float) -> Time:
    seconds, nanoseconds = split_seconds(time_s)
    return Time(sec=seconds, nanosec=nanoseconds)


class OutputMessages:
    """`odometry`, `pose` and the TF transform of one output, rewritten in place each time
    (publishing serialises a message at once, so one object per topic serves every output)."""

    def __init__(self, map_frame: str, base_link_frame: str) -> None:
        self.odometry = Odometry(header=Header(frame_id=map_frame), child_frame_id=base_link_frame)
        self.pose = PoseWithCovarianceStamped(header=Header(frame_id=map_frame))
        self.pose.pose = self.odometry.pose  # the same PoseWithCovariance, filled once
        self.transform = TransformStamped(header=Header(frame_id=map_frame), child_frame_id=base_link_frame)

    def fill(self, output: EstimateOutput, stamp: Time) -> None:
        covariances = odometry_covariances(output.quaternion, output.velocity_m_s, output.covariance)
        odometry = self.odometry
        odometry.header.stamp = self.pose.header.stamp = self.transform.header.stamp = stamp
        pose = odometry.pose.pose
        position, orientation = pose.position, pose.orientation
        position.x, position.y, position.z = output.position_m
        orientation.w, orientation.x, orientation.y, orientation.z = output.quaternion
        odometry.pose.covariance = covariances.pose.reshape(-1)
        twist = odometry.twist.twist
        twist.linear.x, twist.linear.y, twist.linear.z = covariances.body_velocity_m_s.tolist()
        twist.angular.x, twist.angular.y, twist.angular.z = output.rate_rad_s
        odometry.twist.covariance = covariances.twist.reshape(-1)
        transform = self.transform.transform
        transform.translation.x, transform.translation.y, transform.translation.z = output.position_m
        transform.rotation = orientation


def innovation_message(innovation: Innovation, frame_id: str) -> TdoaInnovation:
    return TdoaInnovation(
        header=Header(stamp=to_stamp(innovation.time_s), frame_id=frame_id), anchor_a=innovation.anchor_a,
        anchor_b=innovation.anchor_b, innovation=innovation.innovation_m,
        innovation_variance=innovation.innovation_variance_m2,
        mahalanobis_distance=innovation.mahalanobis_distance, accepted=bool(innovation.accepted))


def pose_covariance_of(message: PoseWithCovarianceStamped) -> np.ndarray:
    return np.asarray(message.pose.covariance, dtype=float).reshape(6, 6)
