"""What `play` publishes: profiles, remapping, and damaged bags played up to the damage."""

import shutil
import subprocess

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from uwb_bag.playback import BagPlayback
from uwb_bag.reader import UTIL_LAYOUT, BagError, read_flight
from uwb_bag.typestore import project_typestore
from uwb_common.simulation.flight import FlightPlan
from uwb_common.testing import executable_path

UTIL_MESSAGES = 15735 + 54964 + 15567  # 0426-traj1: TDOA, IMU, truth


@pytest.fixture(scope="module")
def util_bag(util_data_dir):
    return util_data_dir / "0426-traj1.bag"


@pytest.fixture(scope="module")
def project_bag(tmp_path_factory, simulate, write_project_bag):
    """A simulated flight long enough for its MCAP file to hold several chunks (1 MiB each)."""
    flight = simulate(61, plan=FlightPlan(duration_s=25.0, hold_s=1.0))
    return write_project_bag(tmp_path_factory.mktemp("project") / "bag", flight)


def played(playback, **window):
    """{published topic name: [CDR, ...]} and the log times, of one pass."""
    by_topic, times = {}, []
    for log_time_ns, index, data in playback.messages(**window):
        by_topic.setdefault(playback.topics[index].name, []).append(data)
        times.append(log_time_ns)
    return by_topic, times


def damaged_copy(source, destination, damage):
    """A copy of a bag file (or of the one file in a bag directory) with `damage(bytes)` applied."""
    if source.is_dir():
        shutil.copytree(source, destination)
        (target,) = destination.glob("*.mcap")
    else:
        shutil.copy(source, destination)
        target = destination
    target.write_bytes(damage(target.read_bytes()))
    return destination


def test_the_util_profile_publishes_the_project_topics_in_si_units(util_bag):
    playback = BagPlayback([util_bag], "util")
    assert sorted((t.name, t.msgtype) for t in playback.topics) == [
        ("imu", "sensor_msgs/msg/Imu"), ("tdoa", "uwb_tdoa_msgs/msg/Tdoa"),
        ("truth", "geometry_msgs/msg/PoseWithCovarianceStamped")]
    messages, _ = played(playback, stop_ns=playback.start_ns + 2_000_000_000)
    typestore, flight = project_typestore(), read_flight([util_bag], UTIL_LAYOUT)
    tdoa = [typestore.deserialize_cdr(data, "uwb_tdoa_msgs/msg/Tdoa") for data in messages["tdoa"]]
    np.testing.assert_allclose([(m.anchor_a, m.anchor_b, m.distance_diff) for m in tdoa],
                               flight.tdoa[:len(tdoa), 1:4], rtol=1e-6)
    imu = [typestore.deserialize_cdr(data, "sensor_msgs/msg/Imu") for data in messages["imu"]]
    accel = [(m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z) for m in imu]
    gyro = [(m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z) for m in imu]
    np.testing.assert_allclose(np.hstack([accel, gyro]), flight.imu[:len(imu), 1:7], rtol=1e-12)


def test_a_ros2_bag_passes_through_unchanged_in_log_time_order(project_bag):
    playback = BagPlayback([project_bag])
    messages, times = played(playback)
    with AnyReader([project_bag]) as reader:
        recorded = {}
        for connection, _, raw in reader.messages():
            recorded.setdefault(connection.topic, []).append(bytes(raw))
    assert messages == recorded
    assert times == sorted(times)


def test_topics_can_be_chosen_and_remapped(project_bag):
    playback = BagPlayback([project_bag], topics=["/imu", "/tdoa"], remaps={"/imu": "imu_raw"})
    assert sorted(topic.name for topic in playback.topics) == ["/tdoa", "imu_raw"]


def test_a_topic_the_bag_lacks_is_refused_with_what_it_holds(project_bag):
    with pytest.raises(BagError, match=r"no topic\(s\) /odom; the bag holds /imu, /tdoa, /truth"):
        BagPlayback([project_bag], topics=["/odom"])


def test_types_the_caller_cannot_publish_are_skipped_with_the_reason(project_bag):
    playback = BagPlayback([project_bag], is_publishable=lambda msgtype: msgtype != "uwb_tdoa_msgs/msg/Tdoa")
    assert playback.skipped == {"/tdoa": "type uwb_tdoa_msgs/msg/Tdoa is not installed"}


def test_a_missing_bag_is_named(tmp_path):
    with pytest.raises(BagError, match="bag not found"):
        BagPlayback([tmp_path / "absent.bag"])


def test_a_ros1_bag_with_a_corrupt_chunk_plays_up_to_it(util_bag, tmp_path):
    def zero_the_middle(data):
        middle = len(data) // 2
        return data[:middle] + bytes(2000) + data[middle + 2000:]

    playback = BagPlayback([damaged_copy(util_bag, tmp_path / "corrupt.bag", zero_the_middle)], "util")
    _, times = played(playback)
    assert 0.3 * UTIL_MESSAGES < len(times) < UTIL_MESSAGES
    assert f"damaged after log time {times[-1] * 1e-9:.3f} s" in playback.damage


def test_a_ros1_bag_cut_short_is_refused_with_the_reason(util_bag, tmp_path):
    with pytest.raises(BagError, match="Bag index looks damaged"):
        BagPlayback([damaged_copy(util_bag, tmp_path / "cut.bag", lambda data: data[:len(data) // 2])], "util")


def test_an_mcap_bag_cut_short_plays_up_to_the_cut(project_bag, tmp_path):
    whole = len(played(BagPlayback([project_bag]))[1])
    playback = BagPlayback([damaged_copy(project_bag, tmp_path / "cut", lambda data: data[:3 * len(data) // 4])])
    _, times = played(playback)
    assert playback.read_front_to_back
    assert 0.3 * whole < len(times) < whole
    assert "cut short or damaged" in playback.damage


def test_an_mcap_chunk_that_loses_messages_silently_is_reported_as_damage(project_bag, tmp_path):
    def zero_the_middle(data):
        middle = len(data) // 2
        return data[:middle] + bytes(100_000) + data[middle + 100_000:]

    playback = BagPlayback([damaged_copy(project_bag, tmp_path / "zeroed", zero_the_middle)])
    played(playback)
    assert playback.damage is not None and "could not be read" in playback.damage


def run_play(*arguments):
    return subprocess.run([str(executable_path("uwb_bag", "play")), *map(str, arguments)], capture_output=True,
                          text=True, timeout=60)


def test_play_of_a_damaged_bag_publishes_up_to_the_damage_then_exits_1(project_bag, tmp_path):
    bag = damaged_copy(project_bag, tmp_path / "cut", lambda data: data[:3 * len(data) // 4])
    completed = run_play(bag, "--rate", "50")
    assert completed.returncode == 1
    assert "play: published" in completed.stdout and "stopped:" in completed.stderr


@pytest.mark.parametrize(("arguments", "message"), [
    (["--rate", "0"], "--rate must be > 0"),
    (["--remap", "imu"], "--remap takes FROM:=TO"),
    (["--topics", "/odom"], "no topic(s) /odom"),
    (["--start-offset", "1000"], "is past the bag's end"),
    (["--wait-for", "odom", "--wait-timeout", "1"], "is not played"),
])
def test_play_refuses_bad_arguments_with_one_line(project_bag, arguments, message):
    completed = run_play(project_bag, *arguments)
    assert completed.returncode == 2
    assert message in completed.stderr and "Traceback" not in completed.stderr
