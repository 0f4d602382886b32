"""Reading flights: ROS 2 MCAP and sqlite3 bags, the real UTIL ROS 1 bags, clear errors."""

import numpy as np
import pytest
from rosbags.convert import convert
from rosbags.typesys import Stores, get_typestore

from uwb_bag.reader import UTIL_LAYOUT, BagError, project_layout, read_flight
from uwb_common.simulation.flight import FlightPlan

LAYOUT = project_layout(truth_topic="/truth")
SHORT = FlightPlan(duration_s=1.0)


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_project_bag_reads_back_what_was_written(tmp_path, simulate, write_project_bag, storage):
    flight = simulate(0, plan=SHORT)
    flight.tdoa[::3, 4] = 0.04  # some messages carry their own variance
    bag = write_project_bag(tmp_path / "bag", flight, storage)
    read = read_flight([bag], LAYOUT)
    assert np.allclose(read.imu, flight.imu, atol=1e-9)
    assert np.allclose(read.tdoa, flight.tdoa, atol=1e-9)
    assert np.allclose(read.truth[:, 1:], flight.truth_position_m[::4], atol=1e-12)


def test_truth_with_covariance_reads_the_same_positions(tmp_path, simulate, write_project_bag):
    flight = simulate(0, plan=SHORT)
    bag = write_project_bag(tmp_path / "bag", flight, truth_type="geometry_msgs/msg/PoseWithCovarianceStamped")
    assert np.allclose(read_flight([bag], LAYOUT).truth[:, 1:], flight.truth_position_m[::4], atol=1e-12)


def test_util_bag_is_converted_to_si_units(util_data_dir):
    flight = read_flight([util_data_dir / "0426-traj1.bag"], UTIL_LAYOUT)
    assert (len(flight.imu), len(flight.tdoa), len(flight.truth)) == (54964, 15735, 15567)
    still_accel = np.linalg.norm(flight.imu[:100, 1:4], axis=1).mean()
    assert still_accel == pytest.approx(9.78, abs=0.05)
    assert np.abs(flight.imu[:100, 4:7]).max() < 0.2  # rad/s, not deg/s


def test_util_bag_converted_to_ros2_reads_the_same(tmp_path, util_data_dir):
    """The UTIL layout in a ROS 2 MCAP bag (CDR alignment, cf_msgs/Tdoa from the source)."""
    source = util_data_dir / "0426-traj5.bag"
    converted = tmp_path / "traj5"
    convert(srcs=[source], dst=converted, dst_storage="mcap", dst_version=9, compress=None, compress_mode="file",
            default_typestore=get_typestore(Stores.ROS2_JAZZY), typestore=None, exclude_topics=[],
            include_topics=[], exclude_msgtypes=[], include_msgtypes=[])
    original, ros2 = read_flight([source], UTIL_LAYOUT), read_flight([converted], UTIL_LAYOUT)
    for name in ("imu", "tdoa", "truth"):
        assert np.array_equal(getattr(original, name), getattr(ros2, name)), name


def test_missing_bag_is_named(tmp_path):
    with pytest.raises(BagError, match=r"bag not found: .*absent\.bag"):
        read_flight([tmp_path / "absent.bag"], UTIL_LAYOUT)


def test_directory_that_is_not_a_bag_is_named(tmp_path):
    (tmp_path / "not_a_bag").mkdir()
    with pytest.raises(BagError, match=r"cannot read .*not_a_bag"):
        read_flight([tmp_path / "not_a_bag"], UTIL_LAYOUT)


def test_missing_topic_error_lists_what_the_bag_holds(tmp_path, simulate, write_project_bag):
    bag = write_project_bag(tmp_path / "bag", simulate(0, plan=SHORT))
    expected = r"missing topic\(s\) /imu_data, /tdoa_data; the bag holds: /imu \(sensor_msgs/msg/Imu\)"
    with pytest.raises(BagError, match=expected):
        read_flight([bag], UTIL_LAYOUT)


def test_unexpected_message_type_is_named(tmp_path, simulate, write_project_bag):
    bag = write_project_bag(tmp_path / "bag", simulate(0, plan=SHORT))
    with pytest.raises(BagError, match="/truth has type geometry_msgs/msg/PoseStamped, expected one of"):
        read_flight([bag], project_layout(tdoa_topic="/truth", truth_topic=None))


def test_fields_in_another_order_are_read_by_name(tmp_path, simulate, write_project_bag):
    reordered = "std_msgs/Header header\nfloat64 distance_diff\nuint8 anchor_a\nuint8 anchor_b\nfloat64 variance\n"
    flight = simulate(0, plan=SHORT)
    bag = write_project_bag(tmp_path / "bag", flight, tdoa_definition=reordered)
    assert np.allclose(read_flight([bag], LAYOUT).tdoa, flight.tdoa, atol=1e-9)


def test_message_lacking_a_needed_field_is_refused(tmp_path, simulate, write_project_bag):
    without_variance = "std_msgs/Header header\nuint8 anchor_a\nuint8 anchor_b\nfloat64 distance_diff\n"
    bag = write_project_bag(tmp_path / "bag", simulate(0, plan=SHORT), tdoa_definition=without_variance)
    with pytest.raises(BagError, match=r"/tdoa \(uwb_tdoa_msgs/msg/Tdoa\) lacks a field the replay needs"):
        read_flight([bag], LAYOUT)


def test_parts_of_a_split_recording_read_as_the_whole(tmp_path, simulate, write_project_bag):
    flight = simulate(0, plan=SHORT)
    whole = read_flight([write_project_bag(tmp_path / "whole", flight)], LAYOUT)
    parts = [write_project_bag(tmp_path / name, flight, window_s=window)
             for name, window in (("part_1", (-np.inf, 0.5)), ("part_0", (0.5, np.inf)))]
    joined = read_flight(parts, LAYOUT)
    assert np.array_equal(joined.imu, whole.imu) and np.array_equal(joined.tdoa, whole.tdoa)


def test_two_flights_passed_as_one_recording_are_refused(util_data_dir):
    with pytest.raises(BagError, match=r"traj1\.bag and .*traj2\.bag overlap by [\d.]+ s: they are not parts of one"):
        read_flight([util_data_dir / "0426-traj2.bag", util_data_dir / "0426-traj1.bag"], UTIL_LAYOUT)


def test_bags_that_overlap_in_time_are_refused(tmp_path, simulate, write_project_bag):
    flight = simulate(0, plan=FlightPlan(duration_s=4.0))
    parts = [write_project_bag(tmp_path / name, flight, window_s=window)
             for name, window in (("a", (-np.inf, 3.0)), ("b", (1.0, np.inf)))]
    with pytest.raises(BagError, match=r"overlap by 2\.0 s"):
        read_flight(parts, LAYOUT)


def test_rows_keep_the_order_and_log_times_they_were_recorded_in(tmp_path, simulate, write_project_bag):
    flight = simulate(0, plan=SHORT)
    read = read_flight([write_project_bag(tmp_path / "bag", flight, clock_jump_s=(0.5, -10.0))], LAYOUT)
    later = flight.imu[:, 0] >= 0.5
    assert np.allclose(read.imu[:, 0], np.where(later, flight.imu[:, 0] - 10.0, flight.imu[:, 0]))
    assert np.array_equal(read.imu_arrival_ns, np.round(flight.imu[:, 0] * 1e9).astype(np.int64))
