"""The replay tool: estimate bag, report, plot, and clear errors; on simulated and real flights."""

import dataclasses
import json
import os
import signal
import subprocess
import time
from types import SimpleNamespace

import numpy as np
import psutil
import pytest
import yaml
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from uwb_bag.typestore import project_typestore
from uwb_common.core.anchors import load_anchors, parse_anchors
from uwb_common.ros.paths import resolve_path
from uwb_common.simulation.flight import FlightPlan
from uwb_common.testing import executable_path
from uwb_eskf.core.config import EskfConfig
from uwb_eskf.offline import INSTALLED_PARAMS, load_config
from uwb_eskf.replay import main

PLAN = FlightPlan(duration_s=8.0, hold_s=1.0)


@pytest.fixture(scope="module")
def project_bag(tmp_path_factory, simulate_with, write_project_bag):
    """A simulated flight in a project-profile bag (read-only input to every replay here), and the flight."""
    flight = simulate_with(EskfConfig(), 21, plan=PLAN)
    return write_project_bag(tmp_path_factory.mktemp("project_bag") / "flight", flight), flight


def run_replay(directory, bag, anchors_path, *extra):
    output, report = directory / "estimate", directory / "report.json"
    status = main([str(bag), "--anchors", str(anchors_path), "--output", str(output), "--report", str(report),
                   "--truth-topic", "/truth", *extra])
    return status, output, report


@pytest.fixture(scope="module")
def replayed(tmp_path_factory, project_bag, config_dir):
    """One replay of `project_bag` with a plot: what the tests below inspect."""
    directory = tmp_path_factory.mktemp("replay")
    bag, flight = project_bag
    plot = directory / "plot.png"
    status, output, report = run_replay(directory, bag, config_dir / "anchors" / "util_0426.yaml", "--plot", str(plot))
    assert status == 0
    return SimpleNamespace(flight=flight, topics=read_topics(output), report=json.loads(report.read_text()), plot=plot,
                           output=output)


def read_topics(path):
    with AnyReader([path], default_typestore=project_typestore()) as reader:
        messages = {}
        for connection, _, raw in reader.messages():
            messages.setdefault(connection.topic, []).append(reader.deserialize(raw, connection.msgtype))
        return messages


def test_odometry_is_stamped_with_the_data_time(replayed):
    stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in replayed.topics["/eskf/odometry"]])
    assert replayed.flight.imu[0, 0] <= stamps[0] and stamps[-1] <= replayed.flight.imu[-1, 0]
    assert np.all(np.diff(stamps) > 0)


def test_odometry_pose_covariance_is_symmetric_positive_definite(replayed):
    covariance = replayed.topics["/eskf/odometry"][-1].pose.covariance.reshape(6, 6)
    assert np.allclose(covariance, covariance.T) and np.all(np.linalg.eigvalsh(covariance) > 0)


def test_odometry_frames_are_the_anchors_frame_and_base_link(replayed):
    odometry = replayed.topics["/eskf/odometry"][-1]
    assert odometry.header.frame_id == "map" and odometry.child_frame_id == "base_link"


def test_odometry_ends_near_the_truth(replayed):
    position = replayed.topics["/eskf/odometry"][-1].pose.pose.position
    assert np.linalg.norm([position.x, position.y, position.z] - replayed.flight.truth_position_m[-1]) < 0.3


def test_estimate_bag_holds_every_tdoa_update_for_audit(replayed):
    innovations, report = replayed.topics["/eskf/innovations"], replayed.report
    assert len(innovations) == report["n_tdoa_accepted"] + report["n_tdoa_rejected"]
    assert sum(not m.accepted for m in innovations) == report["n_tdoa_rejected"]


def test_innovation_messages_carry_the_mahalanobis_distance(replayed):
    assert all(m.mahalanobis_distance == pytest.approx(abs(m.innovation) / m.innovation_variance ** 0.5)
               for m in replayed.topics["/eskf/innovations"][:50])


def test_report_counts_every_input_and_every_pair_update(replayed):
    report = replayed.report
    assert report["estimate_topic"] == "/eskf/odometry"
    assert (report["n_imu"], report["n_tdoa"]) == (len(replayed.flight.imu), len(replayed.flight.tdoa))
    assert sum(pair["accepted"] + pair["rejected"] for pair in report["pairs"].values()) == (
        report["n_tdoa_accepted"] + report["n_tdoa_rejected"])


def test_report_holds_wall_time_and_realtime_factor(replayed):
    # An 8 s flight replays in ≈0.1 s: a factor below 1 would mean it is inverted, not a slow machine.
    assert replayed.report["wall_time_s"] > 0 and replayed.report["realtime_factor"] > 1


def test_report_scores_the_estimate_against_the_truth_topic(replayed):
    report = replayed.report
    assert report["recovery_events"] == []
    assert report["rmse_motion_m"] < 0.15 and report["diverged"] is False
    assert set(report["position_nees"]) >= {"mean", "median", "fraction_within_95"}


def test_plot_is_written(replayed):
    assert replayed.plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def mcap_file(bag_directory):
    (path,) = bag_directory.glob("*.mcap")
    return path


def test_estimate_bag_carries_its_report_parameters_and_anchors(replayed, config_dir):
    with mcap_file(replayed.output).open("rb") as stream:
        attachments = {attachment.name: attachment for attachment in make_reader(stream).iter_attachments()}
    assert json.loads(attachments["report.json"].data)["n_imu"] == replayed.report["n_imu"]
    parameters = yaml.safe_load(attachments["eskf.yaml"].data)["/**/eskf_node"]["ros__parameters"]
    assert EskfConfig.from_parameters(parameters) == load_config(resolve_path(INSTALLED_PARAMS))
    attached, used = parse_anchors(yaml.safe_load(attachments["anchors.yaml"].data)), load_anchors(
        config_dir / "anchors" / "util_0426.yaml")
    assert attached.ids == used.ids
    assert np.array_equal(attached.positions_m, used.positions_m)


def test_estimate_bag_file_is_named_after_the_output_and_listed_in_its_metadata(replayed):
    assert [path.name for path in replayed.output.glob("*.mcap")] == [f"{replayed.output.name}.mcap"]
    metadata = yaml.safe_load((replayed.output / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert metadata["relative_file_paths"] == [f"{replayed.output.name}.mcap"]


def test_estimate_bag_metadata_holds_the_key_figures_and_the_rosbag2_record(replayed):
    with mcap_file(replayed.output).open("rb") as stream:
        metadata = {record.name: record.metadata for record in make_reader(stream).iter_metadata()}
    assert float(metadata["uwb_eskf.replay"]["rmse_motion_m"]) == pytest.approx(replayed.report["rmse_motion_m"])
    assert "serialized_metadata" in metadata["rosbag2"]


def test_anchors_absent_from_the_anchors_file_are_counted_and_skipped(tmp_path, project_bag, anchors):
    bag, _ = project_bag
    reduced = tmp_path / "anchors.yaml"
    reduced.write_text("frame_id: map\nanchors:\n" + "".join(
        f"  - id: {i}\n    position: [{x}, {y}, {z}]\n" for i, (x, y, z) in zip(anchors.ids, anchors.positions_m,
                                                                                 strict=True) if i != 7))
    status, _, report_path = run_replay(tmp_path, bag, reduced)
    report = json.loads(report_path.read_text())
    assert status == 0
    assert report["skipped"]["tdoa_unknown_anchor"]["7"] > 0
    assert report["rmse_motion_m"] < 0.2


def test_missing_topics_exit_with_a_message_listing_the_bag(tmp_path, project_bag, config_dir, capsys):
    bag, _ = project_bag
    status, _, _ = run_replay(tmp_path, bag, config_dir / "anchors" / "util_0426.yaml", "--profile", "util")
    assert status == 2
    assert "missing topic(s) /imu_data, /tdoa_data; the bag holds: /imu " in capsys.readouterr().err


def test_existing_output_is_not_overwritten(tmp_path, project_bag, config_dir, capsys):
    bag, _ = project_bag
    (tmp_path / "estimate").mkdir()
    status, _, _ = run_replay(tmp_path, bag, config_dir / "anchors" / "util_0426.yaml")
    assert status == 2 and "exists" in capsys.readouterr().err


def test_unwritable_report_exits_with_a_message_naming_it(tmp_path, project_bag, config_dir, capsys):
    bag, _ = project_bag
    (tmp_path / "report.json").mkdir()
    status, output, _ = run_replay(tmp_path, bag, config_dir / "anchors" / "util_0426.yaml")
    assert status == 2 and "--report" in capsys.readouterr().err and not output.exists()


def test_util_units_read_as_si_are_refused_naming_the_unit_and_leaving_no_output(tmp_path, util_data_dir, capsys):
    output, report = tmp_path / "estimate", tmp_path / "report.json"
    status = main([str(util_data_dir / "0426-traj5.bag"), "--anchors", str(util_data_dir / "anchors_0426.yaml"),
                   "--output", str(output), "--report", str(report), "--tdoa-topic", "/tdoa_data", "--imu-topic",
                   "/imu_data", "--truth-topic", "/pose_data"])
    error = capsys.readouterr().err
    assert status == 2 and "it looks like g" in error and "--profile util" in error
    assert not output.exists() and not report.exists()


def test_the_unit_options_read_an_imu_in_g_and_degrees(tmp_path, project_bag, config_dir, write_project_bag):
    _, flight = project_bag
    imu = flight.imu.copy()
    imu[:, 1:4] /= 9.80665
    imu[:, 4:7] = np.degrees(imu[:, 4:7])
    bag = write_project_bag(tmp_path / "in_g", dataclasses.replace(flight, imu=imu))
    status, _, report = run_replay(tmp_path, bag, config_dir / "anchors" / "util_0426.yaml", "--imu-accel-unit", "g",
                                   "--imu-gyro-unit", "deg/s")
    assert status == 0 and json.loads(report.read_text())["rmse_motion_m"] < 0.2


def test_a_run_that_never_tracks_exits_1_and_says_why(tmp_path, project_bag, anchors, capsys):
    bag, _ = project_bag
    three = tmp_path / "three_anchors.yaml"
    three.write_text("frame_id: map\nanchors:\n" + "".join(
        f"  - id: {i}\n    position: [{x}, {y}, {z}]\n"
        for i, (x, y, z) in list(zip(anchors.ids, anchors.positions_m, strict=True))[:3]))
    status, _, report = run_replay(tmp_path, bag, three)
    error = capsys.readouterr().err
    assert status == 1 and "no estimate: no multilateration fix: TDOA name anchors [3, 4, 5, 6, 7]" in error
    assert json.loads(report.read_text())["no_estimate_reason"].startswith("no multilateration fix")


def test_a_truth_topic_the_bag_lacks_is_named(tmp_path, project_bag, config_dir, capsys):
    bag, _ = project_bag
    status = main([str(bag), "--anchors", str(config_dir / "anchors" / "util_0426.yaml"), "--output",
                   str(tmp_path / "estimate"), "--report", str(tmp_path / "report.json"), "--truth-topic", "/mocap"])
    assert status == 2 and "missing topic(s) /mocap" in capsys.readouterr().err


@pytest.mark.parametrize(("scale", "offset_m", "problem"), [
    (1000.0, 0.0, "are their positions in millimetres?"),
    (1.0, 100.0, "outside the anchors' box: are they in another frame"),
])
def test_anchors_that_do_not_fit_the_recording_are_refused(tmp_path, project_bag, anchors, capsys, scale,
                                                           offset_m, problem):
    bag, _ = project_bag
    wrong = tmp_path / "wrong.yaml"
    wrong.write_text("frame_id: map\nanchors:\n" + "".join(
        f"  - id: {i}\n    position: [{x * scale + offset_m}, {y * scale}, {z * scale}]\n"
        for i, (x, y, z) in zip(anchors.ids, anchors.positions_m, strict=True)))
    status, _, _ = run_replay(tmp_path, bag, wrong)
    assert status == 2 and problem in capsys.readouterr().err


def test_an_output_under_a_file_is_refused_before_any_work(tmp_path, project_bag, config_dir, capsys):
    bag, _ = project_bag
    (tmp_path / "file").write_text("x")
    status = main([str(bag), "--anchors", str(config_dir / "anchors" / "util_0426.yaml"), "--output",
                   str(tmp_path / "file" / "estimate"), "--report", str(tmp_path / "report.json")])
    error = capsys.readouterr().err
    assert status == 2 and "cannot write --output" in error and "Traceback" not in error
    assert sorted(path.name for path in tmp_path.iterdir()) == ["file"]


def test_stamps_that_jump_back_mid_flight_are_a_time_jump_and_are_scored_stretch_by_stretch(
        tmp_path, simulate_with, write_project_bag, config_dir, capsys):
    # The recorder's clock is set back 10 s at 7 s: live, the node would have seen the jump.
    flight = simulate_with(EskfConfig(), 21, plan=FlightPlan(duration_s=14.0, hold_s=1.0))
    bag = write_project_bag(tmp_path / "jumpy", flight, clock_jump_s=(7.0, -10.0))
    parameters = yaml.safe_load((config_dir / "eskf.yaml").read_text())
    parameters["/**/eskf_node"]["ros__parameters"]["reset_on_time_jump_back"] = False  # keep the attitude, fix again
    params_path = tmp_path / "eskf.yaml"
    params_path.write_text(yaml.safe_dump(parameters))
    status, _, report_path = run_replay(tmp_path, bag, config_dir / "anchors" / "util_0426.yaml",
                                        "--params", str(params_path))
    report = json.loads(report_path.read_text())
    assert status == 0 and report["imu_time_jumps"] == 1
    assert [event["cause"][:22] for event in report["recovery_events"]] == ["IMU time jump of -9.99"]
    assert len(report["motion_spans_s"]) == 2 and report["rmse_motion_m"] < 0.2 and not report["diverged"]
    assert "stamps jumped 1 time(s)" in capsys.readouterr().err


def test_installed_replay_localises_a_real_flight(tmp_path, util_data_dir, config_dir):
    report = tmp_path / "report.json"
    completed = subprocess.run(
        [executable_path("uwb_eskf", "replay"), str(util_data_dir / "0426-traj6.bag"), "--profile", "util",
         "--anchors", str(util_data_dir / "anchors_0426.yaml"), "--params", str(config_dir / "eskf.yaml"),
         "--output", str(tmp_path / "out"), "--report", str(report)],
        capture_output=True, text=True, timeout=60, check=False)
    assert completed.returncode == 0, completed.stderr
    figures = json.loads(report.read_text())
    assert figures["diverged"] is False
    assert figures["rmse_motion_m"] <= 0.35 and figures["p95_error_m"] <= 0.7



def test_ctrl_c_twice_while_reading_stops_replay_within_2_s_saying_so_and_writing_nothing(
        tmp_path, util_data_dir, config_dir):
    output, bag = tmp_path / "out", util_data_dir / "0426-traj5.bag"
    process = subprocess.Popen(
        [executable_path("uwb_eskf", "replay"), str(bag), "--profile", "util",
         "--anchors", str(util_data_dir / "anchors_0426.yaml"), "--params", str(config_dir / "eskf.yaml"),
         "--output", str(output), "--report", str(tmp_path / "report.json")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        replay = psutil.Process(process.pid)
        deadline_s = time.monotonic() + 30
        while (str(bag.resolve()) not in (file.path for file in replay.open_files())
               and time.monotonic() < deadline_s):
            time.sleep(0.02)  # until it reads the bag
        for _ in range(2):  # a terminal's Ctrl-C reaches the whole process group, often twice
            os.killpg(process.pid, signal.SIGINT)
            time.sleep(0.05)
        started_s = time.monotonic()
        _, stderr = process.communicate(timeout=10)
        assert time.monotonic() - started_s < 2.0
        assert process.returncode == 130
        assert stderr.splitlines() == [f"replay: interrupted; {output} not written"]
        assert list(tmp_path.iterdir()) == []
    finally:
        process.kill()
        process.wait()
