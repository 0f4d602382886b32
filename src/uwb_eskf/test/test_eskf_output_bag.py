"""The estimate bag's Odometry covariances are in the frames nav_msgs/Odometry defines."""

import math

import numpy as np
from rosbags.highlevel import AnyReader

from uwb_eskf.output_bag import estimate_typestore, write_estimate_bag
from uwb_eskf.replay import Trajectory


def written_odometry(tmp_path, quaternion_wxyz, covariance):
    state = np.zeros(16)
    state[6:10] = quaternion_wxyz
    trajectory = Trajectory(np.array([1.0]), state[None], covariance[None], np.zeros((1, 3)))
    write_estimate_bag(tmp_path / "bag", trajectory, [], "map", "base_link", "/odometry", "/innovations")
    with AnyReader([tmp_path / "bag"], default_typestore=estimate_typestore()) as reader:
        (connection, _, raw), = reader.messages()
        return reader.deserialize(raw, connection.msgtype)


def test_attitude_covariance_is_rotated_from_body_into_the_map_frame(tmp_path):
    covariance = np.eye(15)
    covariance[6:9, 6:9] = np.diag([0.01, 0.04, 0.09])  # δθ about body x, y, z
    yaw_90 = [math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]  # body x along map y
    odometry = written_odometry(tmp_path, yaw_90, covariance)
    attitude = odometry.pose.covariance.reshape(6, 6)[3:, 3:]
    np.testing.assert_allclose(np.diag(attitude), [0.04, 0.01, 0.09], atol=1e-12)


def test_velocity_covariance_is_rotated_from_the_map_into_the_body_frame(tmp_path):
    covariance = np.eye(15)
    covariance[3:6, 3:6] = np.diag([0.01, 0.04, 0.09])  # δv along map x, y, z
    yaw_90 = [math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]
    odometry = written_odometry(tmp_path, yaw_90, covariance)
    linear = odometry.twist.covariance.reshape(6, 6)[:3, :3]
    np.testing.assert_allclose(np.diag(linear), [0.04, 0.01, 0.09], atol=1e-12)
