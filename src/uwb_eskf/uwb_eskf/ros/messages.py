"""The estimator's outputs as ROS messages: odometry, pose and innovations as bytes, TF in place."""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseWithCovarianceStamped, TransformStamped
from std_msgs.msg import Header
from tf2_msgs.msg import TFMessage

from uwb_eskf.core.odometry import odometry_covariances
from uwb_eskf.core.runner import EstimateOutput
from uwb_eskf.ros.wire_format import InnovationWriter, OdometryWriter


class OutputMessages:
    """One output as `odometry` and `pose` bytes (OdometryWriter) and, for `/tf`, a TFMessage of
    one transform rewritten in place (publishing serialises a message at once, so one object
    serves every output); each innovation as bytes (InnovationWriter)."""

    def __init__(self, map_frame: str, base_link_frame: str) -> None:
        self._writer = OdometryWriter(map_frame, base_link_frame)
        self.transforms = TFMessage(transforms=[TransformStamped(header=Header(frame_id=map_frame),
                                                                 child_frame_id=base_link_frame)])
        self.innovation = InnovationWriter(map_frame).write

    def serialise(self, output: EstimateOutput, seconds: int, nanoseconds: int) -> tuple[bytes, bytes]:
        """(Odometry, PoseWithCovarianceStamped) of `output`, stamped (seconds, nanoseconds)."""
        covariances = odometry_covariances(output.quaternion, output.velocity_m_s, output.covariance)
        w, x, y, z = output.quaternion
        return self._writer.write(seconds, nanoseconds, output.position_m, (x, y, z, w), covariances.pose,
                                  covariances.body_velocity_m_s, output.rate_rad_s, covariances.twist)

    def fill_transform(self, output: EstimateOutput, stamp: Time) -> None:
        transform = self.transforms.transforms[0]
        transform.header.stamp = stamp
        translation, rotation = transform.transform.translation, transform.transform.rotation
        translation.x, translation.y, translation.z = output.position_m
        rotation.w, rotation.x, rotation.y, rotation.z = output.quaternion


def pose_covariance_of(message: PoseWithCovarianceStamped) -> np.ndarray:
    return np.asarray(message.pose.covariance, dtype=float).reshape(6, 6)
