"""The main job (scripts/run.sh → scripts/evaluate_util.py) localises a real flight and sets it
against the bound."""

import json
import math
import pathlib
import subprocess
import sys

import pytest
import yaml

SCRIPT = pathlib.Path(__file__).resolve().parents[1] / "scripts" / "evaluate_util.py"
FLIGHT = "0426-traj5"  # TDoA3, one of the shorter flights


@pytest.fixture(scope="module")
def one_flight(tmp_path_factory, util_data_dir):
    """The main job on one flight, run once for the tests that read its outputs."""
    output_dir = tmp_path_factory.mktemp("util")
    result = subprocess.run(
        [sys.executable, str(SCRIPT), "--flights", FLIGHT, "--data-dir", str(util_data_dir),
         "--output-dir", str(output_dir)],
        capture_output=True, text=True, timeout=120,
    )
    assert result.returncode == 0, result.stderr
    return result, output_dir, json.loads((output_dir / "summary.json").read_text())


def test_one_flight_yields_report_plot_bag_and_a_bound_below_the_error(one_flight):
    result, output_dir, summary = one_flight
    assert FLIGHT in result.stdout
    flight = summary[FLIGHT]
    assert flight["pairs_measured"] > 8  # TDoA3: many pairs, not a ring
    assert not flight["diverged"]
    # Real data (NLOS, biases, noise above the filter's σ) stays above the LOS bound.
    assert 0.0 < flight["bound_mean_rmse_m"] < flight["rmse_motion_m"]
    for produced in ("report.json", "trajectory.png", "estimate"):
        assert (output_dir / FLIGHT / produced).exists()


def test_the_bound_along_the_path_is_set_against_the_measured_rmse(one_flight):
    result, _, summary = one_flight
    flight = summary[FLIGHT]
    # σ is the filter's own TDOA noise std.
    params = yaml.safe_load((SCRIPT.parents[1] / "config" / "eskf.yaml").read_text())
    assert flight["bound_sigma_m"] == params["/**/eskf_node"]["ros__parameters"]["tdoa_std_m"]
    for key in ("bound_mean_rmse_m", "bound_rms_m", "rmse_to_bound_ratio"):
        assert math.isfinite(flight[key]) and flight[key] > 0, key
    # The RMS is never below the mean; on this flight both stay below the measured RMSE.
    assert flight["bound_mean_rmse_m"] <= flight["bound_rms_m"] < flight["rmse_motion_m"]
    assert flight["rmse_to_bound_ratio"] == pytest.approx(flight["rmse_motion_m"] / flight["bound_rms_m"])
    assert flight["rmse_to_bound_ratio"] > 1
    assert summary["mean_rmse_to_bound_ratio"] == pytest.approx(flight["rmse_to_bound_ratio"])
    assert f"{flight['rmse_to_bound_ratio']:.2f}" in result.stdout


def run_main_job(*arguments):
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, arguments)], capture_output=True, text=True,
                          timeout=120)


def test_a_missing_data_folder_is_named_in_one_line(tmp_path):
    result = run_main_job("--data-dir", tmp_path / "absent", "--output-dir", tmp_path / "out")
    assert result.returncode == 2
    assert "absent" in result.stderr and "Traceback" not in result.stderr


def test_a_cut_bag_fails_its_flight_and_the_others_still_run(tmp_path, util_data_dir):
    data = tmp_path / "data"
    data.mkdir()
    (data / "anchors_0426.yaml").write_text((util_data_dir / "anchors_0426.yaml").read_text())
    (data / "0426-traj5.bag").write_bytes((util_data_dir / "0426-traj5.bag").read_bytes())
    cut = (util_data_dir / "0426-traj6.bag").read_bytes()
    (data / "0426-traj6.bag").write_bytes(cut[:len(cut) // 2])
    result = run_main_job("--data-dir", data, "--output-dir", tmp_path / "out", "--flights", "0426-traj6",
                          "0426-traj5")
    assert result.returncode == 1
    assert "0426-traj6   failed: cannot read" in result.stdout and "Traceback" not in result.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert "error" in summary["0426-traj6"] and summary["0426-traj5"]["rmse_motion_m"] < 0.3


def test_a_negative_sigma_is_refused(tmp_path):
    result = run_main_job("--sigma-m", "-1", "--output-dir", tmp_path / "out")
    assert result.returncode == 2 and "sigma" in result.stderr
