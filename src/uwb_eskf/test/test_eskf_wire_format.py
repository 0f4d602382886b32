"""The node's serialised inputs and outputs agree with rclpy's (de)serialisation on every message."""

import math

import numpy as np
from geometry_msgs.msg import PoseWithCovarianceStamped
from hypothesis import given, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Imu

from uwb_common.core.time_stamps import split_seconds
from uwb_eskf.core.records import Innovation
from uwb_eskf.ros.wire_format import InnovationWriter, OdometryWriter, imu_fields, tdoa_fields
from uwb_tdoa_msgs.msg import Tdoa, TdoaInnovation

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
frame_ids = st.text(alphabet="abcdefghijklmnopqrstuvwxyz_/0123456789", max_size=24)
stamps = st.tuples(st.integers(-2**31, 2**31 - 1), st.integers(0, 999_999_999))


@settings(max_examples=300, deadline=None)
@given(frame_ids, stamps, st.lists(finite, min_size=6, max_size=6), st.lists(finite, min_size=4, max_size=4))
def test_imu_fields_equal_rclpys(frame_id, stamp, vectors, orientation):
    message = Imu()
    message.header.frame_id = frame_id
    message.header.stamp.sec, message.header.stamp.nanosec = stamp
    a, w = message.linear_acceleration, message.angular_velocity
    a.x, a.y, a.z, w.x, w.y, w.z = vectors
    o = message.orientation
    o.x, o.y, o.z, o.w = orientation
    message.angular_velocity_covariance[4] = 7.0  # neighbours that must not leak into the fields
    message.linear_acceleration_covariance[0] = -3.0
    seconds, nanoseconds, accel, gyro = imu_fields(serialize_message(message))
    assert (seconds, nanoseconds) == stamp
    assert accel == tuple(vectors[:3]) and gyro == tuple(vectors[3:])


@settings(max_examples=300, deadline=None)
@given(frame_ids, stamps, st.integers(0, 255), st.integers(0, 255), finite, finite)
def test_tdoa_fields_equal_rclpys(frame_id, stamp, anchor_a, anchor_b, distance_diff, variance):
    message = Tdoa(anchor_a=anchor_a, anchor_b=anchor_b, distance_diff=distance_diff, variance=variance)
    message.header.frame_id = frame_id
    message.header.stamp.sec, message.header.stamp.nanosec = stamp
    time_s, *fields = tdoa_fields(serialize_message(message))
    assert math.isclose(time_s, stamp[0] + stamp[1] * 1e-9)
    assert fields == [anchor_a, anchor_b, distance_diff, variance]


def test_non_finite_values_come_through_for_the_estimator_to_count():
    message = Imu()
    message.linear_acceleration.x = math.nan
    assert math.isnan(imu_fields(serialize_message(message))[2][0])


@settings(max_examples=200, deadline=None)
@given(frame_ids, frame_ids, stamps, st.lists(finite, min_size=13, max_size=13),
       st.lists(finite, min_size=72, max_size=72))
def test_written_odometry_and_pose_read_back_in_rclpy_as_written(frame_id, child_frame_id, stamp, values, matrices):
    writer = OdometryWriter(frame_id, child_frame_id)
    position, quaternion, linear, angular = values[0:3], values[3:7], values[7:10], values[10:13]
    pose_covariance, twist_covariance = np.reshape(matrices[:36], (6, 6)), np.reshape(matrices[36:], (6, 6))
    odometry_bytes, pose_bytes = writer.write(*stamp, position, quaternion, pose_covariance, linear, angular,
                                              twist_covariance)
    odometry = deserialize_message(odometry_bytes, Odometry)
    pose = deserialize_message(pose_bytes, PoseWithCovarianceStamped)
    for message in (odometry, pose):
        assert (message.header.frame_id, message.header.stamp.sec, message.header.stamp.nanosec) == (frame_id, *stamp)
    assert odometry.child_frame_id == child_frame_id
    for with_covariance in (odometry.pose, pose.pose):
        p, q = with_covariance.pose.position, with_covariance.pose.orientation
        assert [p.x, p.y, p.z, q.x, q.y, q.z, q.w] == position + quaternion
        assert with_covariance.covariance.tolist() == matrices[:36]
    twist = odometry.twist.twist
    assert [twist.linear.x, twist.linear.y, twist.linear.z, twist.angular.x, twist.angular.y, twist.angular.z] == (
        linear + angular)
    assert odometry.twist.covariance.tolist() == matrices[36:]


def test_each_write_is_independent_of_the_last():
    writer = OdometryWriter("map", "base_link")
    first, _ = writer.write(1, 2, (1.0, 2.0, 3.0), (0.0, 0.0, 0.0, 1.0), np.eye(6), (0.0,) * 3, (0.0,) * 3, np.eye(6))
    writer.write(5, 6, (9.0, 9.0, 9.0), (0.0, 0.0, 0.0, 1.0), np.eye(6), (0.0,) * 3, (0.0,) * 3, np.eye(6))
    assert deserialize_message(first, Odometry).pose.pose.position.x == 1.0


@settings(max_examples=200, deadline=None)
@given(frame_ids, st.floats(0.0, 2e9), st.integers(0, 255), st.integers(0, 255), finite,
       st.floats(1e-12, 1e6), st.sampled_from([0.0, 0.25, 1.0]))
def test_written_innovation_reads_back_in_rclpy_as_written(frame_id, time_s, anchor_a, anchor_b, innovation_m,
                                                           variance_m2, weight):
    innovation = Innovation(time_s, anchor_a, anchor_b, innovation_m, variance_m2, weight)
    message = deserialize_message(InnovationWriter(frame_id).write(innovation), TdoaInnovation)
    assert (message.header.frame_id, message.header.stamp.sec, message.header.stamp.nanosec) == (
        frame_id, *split_seconds(time_s))
    assert (message.anchor_a, message.anchor_b, message.innovation, message.innovation_variance) == (
        anchor_a, anchor_b, innovation_m, variance_m2)
    assert message.mahalanobis_distance == innovation.mahalanobis_distance
    assert (message.accepted, message.weight) == (weight > 0.0, weight)
