"""An estimate in the frames nav_msgs/Odometry defines, for the live node and the estimate bag.

Pose in the world (map) frame with the covariance of (δp, δθ), the attitude error rotated
from the body into the world frame (the filter's δθ is local: q_true = q ⊗ Exp(δθ)); twist
in the body (child) frame: the body-frame velocity with its covariance, and the bias-free
rate with the gyro bias covariance.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from uwb_eskf.core.eskf import ErrorState, quaternion_to_matrix

_POSE_STATES = np.ix_(ErrorState.POSE, ErrorState.POSE)


class OdometryCovariances(NamedTuple):
    pose: np.ndarray  # (6, 6): x, y, z, rotation about world x, y, z
    twist: np.ndarray  # (6, 6): body-frame velocity, body rate
    body_velocity_m_s: np.ndarray  # (3,)


def odometry_covariances(quaternion, velocity_m_s, covariance: np.ndarray) -> OdometryCovariances:
    """From the state's attitude (w-first, body→world), world velocity and 15×15 covariance."""
    rotation = np.array(quaternion_to_matrix(*quaternion)).reshape(3, 3)
    to_world = np.eye(6)
    to_world[3:, 3:] = rotation
    pose = to_world @ covariance[_POSE_STATES] @ to_world.T
    twist = np.zeros((6, 6))
    velocity, gyro_bias = ErrorState.VELOCITY, ErrorState.GYRO_BIAS
    twist[:3, :3] = rotation.T @ covariance[velocity, velocity] @ rotation
    twist[3:, 3:] = covariance[gyro_bias, gyro_bias]
    return OdometryCovariances(pose, twist, rotation.T @ np.asarray(velocity_m_s, dtype=float))
