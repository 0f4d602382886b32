"""Fixtures shared by the uwb_eskf tests: the UTIL constellation and simulated flights."""

import dataclasses

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from uwb_common.core.anchors import load_anchors
from uwb_eskf.core.config import EskfConfig
from uwb_eskf.core.measurements import in_arrival_order
from uwb_eskf.core.runner import MeasurementRunner
from uwb_eskf.core.simulator import FlightPlan, TdoaSpec, simulate_flight
from uwb_eskf.output_bag import stamped_header
from uwb_eskf.typestore import uwb_tdoa_msgs_definition

IMU_TYPE, TDOA_TYPE, POSE_TYPE = "sensor_msgs/msg/Imu", "uwb_tdoa_msgs/msg/Tdoa", "geometry_msgs/msg/PoseStamped"
POSE_WITH_COVARIANCE_TYPE = "geometry_msgs/msg/PoseWithCovarianceStamped"


@pytest.fixture(scope="session")
def anchors(config_dir):
    return load_anchors(config_dir / "anchors" / "util_0426.yaml")


@pytest.fixture(scope="session")
def anchor_positions(anchors):
    return {anchor_id: anchors.position_m(anchor_id) for anchor_id in anchors.ids}


@pytest.fixture
def config():
    return EskfConfig()


@pytest.fixture(scope="session")
def simulate_with(anchor_positions):
    """simulate_with(config, seed, plan=..., tdoa=...) → SimulatedFlight with that config's IMU noise."""

    def run(config, seed: int = 0, plan: FlightPlan | None = None, tdoa: TdoaSpec | None = None, **kwargs):
        return simulate_flight(anchor_positions, plan or FlightPlan(), tdoa or TdoaSpec(), config.imu_noise(),
                               config.lever_arm_m, np.random.default_rng(seed), **kwargs)

    return run


@pytest.fixture
def simulate(simulate_with, config):
    """simulate(seed, plan=..., tdoa=...) → SimulatedFlight with the default config's IMU noise."""

    def run(seed: int = 0, **kwargs):
        return simulate_with(config, seed, **kwargs)

    return run


@pytest.fixture
def split():
    """split(flight, at_s) → (before, from_at): the flight's IMU and TDOA cut at `at_s`."""

    def run(flight, at_s: float):
        def part(keep_imu, keep_tdoa):
            return dataclasses.replace(flight, imu=flight.imu[keep_imu], tdoa=flight.tdoa[keep_tdoa])

        imu_early, tdoa_early = flight.imu[:, 0] < at_s, flight.tdoa[:, 0] < at_s
        return part(imu_early, tdoa_early), part(~imu_early, ~tdoa_early)

    return run


@pytest.fixture
def feed():
    """feed(estimator, flight) runs the flight through a MeasurementRunner (stamp order, an
    output after every IMU sample); returns positions per IMU sample (NaN before tracking)."""

    def run(estimator, flight):
        runner = MeasurementRunner(estimator, output_rate_hz=1e9)
        positions = np.full((len(flight.imu), 3), np.nan)
        for output in runner.run(in_arrival_order(flight.imu, flight.tdoa)):
            positions[np.searchsorted(flight.imu[:, 0], output.time_s)] = output.position_m
        return positions

    return run


@pytest.fixture(scope="session")
def write_project_bag():
    """write_project_bag(path, flight, storage="mcap") → a ROS 2 bag with the project's topics:
    /tdoa (uwb_tdoa_msgs/Tdoa), /imu (SI sensor_msgs/Imu), /truth (PoseStamped, or
    `truth_type`).

    `tdoa_definition` replaces the Tdoa definition (same type name, other fields) to test
    that the reader goes by the bag's own definitions. `window_s` = (start, stop) keeps only
    the messages logged in [start, stop) s (one part of a split bag); `clock_jump_s` = (at,
    jump) adds `jump` to every header stamp from log time `at` on (a recorder's clock reset);
    `tdoa_delay_s` logs every TDOA that long after its stamp (a driver that delivers it late)."""

    def write(path, flight, storage: str = "mcap", tdoa_definition: str | None = None, truth_type: str = POSE_TYPE,
              window_s: tuple[float, float] = (-np.inf, np.inf), clock_jump_s: tuple[float, float] = (np.inf, 0.0),
              tdoa_delay_s: float = 0.0):
        typestore = get_typestore(Stores.ROS2_JAZZY)
        typestore.register(get_types_from_msg(tdoa_definition or uwb_tdoa_msgs_definition("Tdoa"), TDOA_TYPE))
        types = typestore.types
        vector, quaternion = types["geometry_msgs/msg/Vector3"], types["geometry_msgs/msg/Quaternion"]
        point, pose = types["geometry_msgs/msg/Point"], types["geometry_msgs/msg/Pose"]
        imu_type, tdoa_type = types[IMU_TYPE], types[TDOA_TYPE]

        def make_header(t):
            return stamped_header(types, t + clock_jump_s[1] if t >= clock_jump_s[0] else t, "map")

        zeros = np.zeros(9)
        records = [(t, "/imu", imu_type(
            header=make_header(t), orientation=quaternion(x=0.0, y=0.0, z=0.0, w=1.0), orientation_covariance=zeros,
            angular_velocity=vector(x=wx, y=wy, z=wz), angular_velocity_covariance=zeros,
            linear_acceleration=vector(x=ax, y=ay, z=az), linear_acceleration_covariance=zeros), IMU_TYPE)
            for t, ax, ay, az, wx, wy, wz in flight.imu.tolist()]
        fields = {field for field, _ in tdoa_type.__dataclass_fields__.items()}
        for t, a, b, diff, variance in flight.tdoa.tolist():
            values = {"anchor_a": int(a), "anchor_b": int(b), "distance_diff": diff, "variance": variance}
            records.append((t + tdoa_delay_s, "/tdoa", tdoa_type(header=make_header(t), **{
                key: value for key, value in values.items() if key in fields}), TDOA_TYPE))
        for k in range(0, len(flight.truth_time_s), 4):
            t = float(flight.truth_time_s[k])
            (x, y, z), (w, qx, qy, qz) = flight.truth_position_m[k], flight.truth_quaternion[k]
            truth_pose = pose(position=point(x=x, y=y, z=z), orientation=quaternion(x=qx, y=qy, z=qz, w=w))
            if truth_type == POSE_WITH_COVARIANCE_TYPE:
                truth_pose = types["geometry_msgs/msg/PoseWithCovariance"](pose=truth_pose, covariance=np.zeros(36))
            records.append((t, "/truth", types[truth_type](header=make_header(t), pose=truth_pose), truth_type))
        records = sorted((record for record in records if window_s[0] <= record[0] < window_s[1]),
                         key=lambda record: record[0])
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        with Writer(path, version=9, storage_plugin=plugin) as writer:
            connections = {topic: writer.add_connection(topic, msgtype, typestore=typestore)
                           for topic, msgtype in (("/imu", IMU_TYPE), ("/tdoa", TDOA_TYPE),
                                                  ("/truth", truth_type))}
            for t, topic, message, msgtype in records:
                writer.write(connections[topic], round(t * 1e9), typestore.serialize_cdr(message, msgtype))
        return path

    return write
