"""The replay tool: estimate bag, report, plot, and clear errors; on simulated and real flights."""

import json
import subprocess

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from uwb_common.testing import executable_path
from uwb_eskf.core.simulator import FlightPlan
from uwb_eskf.output_bag import estimate_typestore
from uwb_eskf.replay import main

PLAN = FlightPlan(duration_s=8.0, hold_s=1.0)


@pytest.fixture
def project_bag(tmp_path, simulate, write_project_bag):
    flight = simulate(21, plan=PLAN)
    return write_project_bag(tmp_path / "flight", flight), flight


def run_replay(tmp_path, bag, anchors_path, *extra):
    output, report = tmp_path / "estimate", tmp_path / "report.json"
    status = main([str(bag), "--anchors", str(anchors_path), "--output", str(output), "--report", str(report),
                   "--truth-topic", "/truth", *extra])
    return status, output, report


def read_topics(path):
    with AnyReader([path], default_typestore=estimate_typestore()) as reader:
        messages = {}
        for connection, _, raw in reader.messages():
            messages.setdefault(connection.topic, []).append(reader.deserialize(raw, connection.msgtype))
        return messages


def test_estimate_bag_holds_odometry_with_full_covariance_at_data_time(tmp_path, project_bag, config_dir):
    bag, flight = project_bag
    status, output, _ = run_replay(tmp_path, bag, config_dir / "anchors" / "util_0426.yaml")
    assert status == 0
    odometry = read_topics(output)["/eskf/odometry"]
    stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in odometry])
    assert flight.imu[0, 0] <= stamps[0] and stamps[-1] <= flight.imu[-1, 0]
    assert np.all(np.diff(stamps) > 0)
    covariance = odometry[-1].pose.covariance.reshape(6, 6)
    assert np.allclose(covariance, covariance.T) and np.all(np.linalg.eigvalsh(covariance) > 0)
    assert odometry[-1].header.frame_id == "map" and odometry[-1].child_frame_id == "base_link"
    position = odometry[-1].pose.pose.position
    assert np.linalg.norm([position.x, position.y, position.z] - flight.truth_position_m[-1]) < 0.3


def test_estimate_bag_holds_every_tdoa_update_for_audit(tmp_path, project_bag, config_dir):
    bag, _ = project_bag
    _, output, report_path = run_replay(tmp_path, bag, config_dir / "anchors" / "util_0426.yaml")
    report = json.loads(report_path.read_text())
    innovations = read_topics(output)["/eskf/innovations"]
    assert len(innovations) == report["n_tdoa_accepted"] + report["n_tdoa_rejected"]
    assert sum(not m.accepted for m in innovations) == report["n_tdoa_rejected"]
    assert all(m.mahalanobis_distance == pytest.approx(abs(m.innovation) / m.innovation_variance ** 0.5)
               for m in innovations[:50])


def test_report_holds_counts_timing_and_accuracy(tmp_path, project_bag, config_dir):
    bag, flight = project_bag
    _, _, report_path = run_replay(tmp_path, bag, config_dir / "anchors" / "util_0426.yaml")
    report = json.loads(report_path.read_text())
    assert report["estimate_topic"] == "/eskf/odometry"
    assert (report["n_imu"], report["n_tdoa"]) == (len(flight.imu), len(flight.tdoa))
    assert sum(pair["accepted"] + pair["rejected"] for pair in report["pairs"].values()) == (
        report["n_tdoa_accepted"] + report["n_tdoa_rejected"])
    assert report["recovery_events"] == []
    assert report["wall_time_s"] > 0 and report["realtime_factor"] > 1
    assert report["rmse_motion_m"] < 0.15 and report["diverged"] is False
    assert set(report["position_nees"]) >= {"mean", "median", "fraction_within_95"}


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


def test_plot_is_written(tmp_path, project_bag, config_dir):
    bag, _ = project_bag
    plot = tmp_path / "plot.png"
    run_replay(tmp_path, bag, config_dir / "anchors" / "util_0426.yaml", "--plot", str(plot))
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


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

