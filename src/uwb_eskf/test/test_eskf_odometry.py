"""Odometry covariances are in the frames nav_msgs/Odometry defines."""

import math

import numpy as np

from uwb_eskf.core.odometry import odometry_covariances

YAW_90 = (math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4))  # body x along world y


def test_attitude_covariance_is_rotated_from_body_into_the_map_frame():
    covariance = np.eye(15)
    covariance[6:9, 6:9] = np.diag([0.01, 0.04, 0.09])  # δθ about body x, y, z
    attitude = odometry_covariances(YAW_90, (0.0, 0.0, 0.0), covariance).pose[3:, 3:]
    np.testing.assert_allclose(np.diag(attitude), [0.04, 0.01, 0.09], atol=1e-12)


def test_velocity_covariance_is_rotated_from_the_map_into_the_body_frame():
    covariance = np.eye(15)
    covariance[3:6, 3:6] = np.diag([0.01, 0.04, 0.09])  # δv along map x, y, z
    linear = odometry_covariances(YAW_90, (0.0, 0.0, 0.0), covariance).twist[:3, :3]
    np.testing.assert_allclose(np.diag(linear), [0.04, 0.01, 0.09], atol=1e-12)


def test_velocity_is_expressed_in_the_body_frame():
    velocity = odometry_covariances(YAW_90, (0.0, 1.0, 0.0), np.eye(15)).body_velocity_m_s
    np.testing.assert_allclose(velocity, [1.0, 0.0, 0.0], atol=1e-12)
