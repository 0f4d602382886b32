"""eskf_node's `set_pose` and `reset` under malformed requests (hypothesis): every request is
answered within the timeout with success = false and a reason or success = true and what was
done, the node keeps running on IMU samples from whatever pose it took, and tracks from a
valid pose after. One node serves every example of the test (module-scoped, so hypothesis
reuses it legitimately)."""

import itertools

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger

from uwb_common.core.ros_environment import require_loopback
from uwb_common.processes import write_params_file
from uwb_common.testing import NodeProcess, RosProbe
from uwb_tdoa_msgs.srv import SetPose

ANSWER_TIMEOUT_S = 10.0


@pytest.fixture(scope="module")
def eskf_node(tmp_path_factory, config_dir):
    require_loopback()
    directory = tmp_path_factory.mktemp("eskf_services_fuzz")
    parameters = write_params_file(directory / "params.yaml", {
        "anchors_file": str(config_dir / "anchors" / "util_0426.yaml"), "expected_imu_rate_hz": 200.0})
    node = NodeProcess("uwb_eskf", "eskf_node", directory / "node.log",
                       params_files=[config_dir / "eskf.yaml", parameters])
    yield node
    node.stop()


@pytest.fixture(scope="module")
def clients(eskf_node):
    probe = RosProbe()
    services = {SetPose: probe.node.create_client(SetPose, "/set_pose"),
                Trigger: probe.node.create_client(Trigger, "/reset")}
    for client in services.values():
        probe.spin_until(client.service_is_ready, 20.0, f"service {client.srv_name}")
    imu = probe.node.create_publisher(Imu, "/imu", qos_profile_sensor_data)
    probe.spin_until(lambda: imu.get_subscription_count() > 0, 20.0, "the node's imu subscription")
    yield probe, services, imu
    probe.close()


_stamps_ns = itertools.count(1_000_000_000, 5_000_000)  # 200 Hz, increasing across examples


def call(clients, node, request):
    """The service's answer, then a few level IMU samples for the estimator to run on from it."""
    probe, services, imu = clients
    future = services[SetPose if isinstance(request, SetPose.Request) else Trigger].call_async(request)
    probe.spin_until(lambda: future.done() or node.returncode is not None, ANSWER_TIMEOUT_S, "the service response")
    assert node.returncode is None, f"eskf_node died ({node.returncode}):\n{node.output()[-3000:]}"
    for _ in range(4):
        stamp_ns = next(_stamps_ns)
        sample = Imu()
        sample.header.stamp.sec, sample.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        sample.header.frame_id = "imu"
        sample.linear_acceleration.z = 9.81
        imu.publish(sample)
    return future.result()


any_float = st.one_of(st.floats(), st.sampled_from([0.0, -0.0, 5e-324, 1e-300, 1e150, 1e300, -1e300]))
quaternions = st.one_of(st.tuples(*[any_float] * 4), st.sampled_from(
    [(0.0, 0.0, 0.0, 0.0), (1e-7, 0.0, 0.0, 0.0), (2.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), (-1.0, 0.0, 0.0, 0.0)]))


@st.composite
def covariances(draw):
    kind = draw(st.sampled_from(["diagonal", "random", "one entry"]))
    if kind == "diagonal":
        matrix = np.diag(draw(st.lists(any_float, min_size=6, max_size=6)))
    elif kind == "random":
        matrix = np.array(draw(st.lists(any_float, min_size=36, max_size=36))).reshape(6, 6)
    else:
        matrix = np.diag([0.01] * 3 + [0.001] * 3)
        matrix.flat[draw(st.integers(0, 35))] = draw(any_float)
    return matrix.ravel().tolist()


def set_frame(request, frame):
    request.pose.header.frame_id = frame


def set_position(request, xyz):
    position = request.pose.pose.pose.position
    position.x, position.y, position.z = xyz


def set_orientation(request, wxyz):
    orientation = request.pose.pose.pose.orientation
    orientation.w, orientation.x, orientation.y, orientation.z = wxyz


def set_covariance(request, values):
    request.pose.pose.covariance = values


MUTATIONS = [
    (set_frame, st.one_of(st.sampled_from(["", "odom", "/map", "map ", "MAP"]), st.text(max_size=12))),
    (set_position, st.tuples(*[st.one_of(st.floats(-5.0, 5.0), any_float)] * 3)),
    (set_orientation, quaternions),
    (set_covariance, covariances()),
]


@st.composite
def set_pose_requests(draw):
    """A valid pose with one to three of its parts malformed (so that every check is reached)."""
    request = valid_pose()
    for mutate, values in draw(st.lists(st.sampled_from(MUTATIONS), min_size=1, max_size=3, unique=True)):
        mutate(request, draw(values))
    return request


def valid_pose() -> SetPose.Request:
    request = SetPose.Request()
    request.pose.header.frame_id = "map"
    request.pose.pose.pose.position.z = 1.0
    request.pose.pose.pose.orientation.w = 1.0
    return request


@settings(max_examples=40, deadline=None)
@given(st.one_of(set_pose_requests(), st.just(Trigger.Request())))
@example(valid_pose())
def test_malformed_requests_are_answered_with_a_reason(eskf_node, clients, request):
    response = call(clients, eskf_node, request)
    assert response.message.strip(), "an answer without a message"


def test_the_node_tracks_from_a_valid_pose_after_the_malformed_requests(eskf_node, clients):
    probe = clients[0]
    odometry = []
    probe.node.create_subscription(Odometry, "/odometry", odometry.append, 100)
    probe.spin_until(lambda: probe.node.count_publishers("/odometry") > 0, 10.0, "the node's odometry")
    response = call(clients, eskf_node, valid_pose())
    assert response.success, response.message
    probe.spin_until(lambda: any(abs(m.pose.pose.position.z - 1.0) < 0.1 for m in odometry), 10.0,
                     "odometry from the pose set")
    assert call(clients, eskf_node, Trigger.Request()).success
    assert eskf_node.returncode is None
