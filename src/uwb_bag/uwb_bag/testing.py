"""Test helpers of uwb_bag for every package's tests (a pytest plugin: the root conftest loads it).

`write_project_bag` writes a simulated flight (uwb_common.simulation.flight) as a ROS 2 bag with
the project's topics, with the defects a reader must handle on request; `played_records` is
what `play` publishes of a recording, to compare a recording of it with.
"""

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from uwb_bag.playback import IMU_TYPE, BagPlayback
from uwb_bag.typestore import TDOA_TYPE, stamped_header, uwb_tdoa_msgs_definition

POSE_TYPE = "geometry_msgs/msg/PoseStamped"
POSE_WITH_COVARIANCE_TYPE = "geometry_msgs/msg/PoseWithCovarianceStamped"


def played_records(bags, profile: str, duration_s: float) -> list[tuple[int, str, bytes]]:
    """(log time ns, topic, CDR) of what `play BAGS --profile PROFILE --duration S` publishes."""
    playback = BagPlayback(bags, profile)
    try:
        return [(log_time_ns, f"/{playback.topics[index].name}", bytes(data)) for log_time_ns, index, data in
                playback.messages(playback.start_ns, playback.start_ns + round(duration_s * 1e9))]
    finally:
        playback.close()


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
