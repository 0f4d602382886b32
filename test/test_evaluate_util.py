"""The main job (scripts/run.sh → scripts/evaluate_util.py) localises a real flight and sets it
against the bound."""

import json
import pathlib
import subprocess
import sys

SCRIPT = pathlib.Path(__file__).resolve().parents[1] / "scripts" / "evaluate_util.py"


def test_one_flight_yields_report_plot_bag_and_a_bound_below_the_error(tmp_path, util_data_dir):
    result = subprocess.run(
        [sys.executable, str(SCRIPT), "--flights", "0426-traj5", "--data-dir", str(util_data_dir),
         "--output-dir", str(tmp_path)],
        capture_output=True, text=True, timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert "0426-traj5" in result.stdout
    summary = json.loads((tmp_path / "summary.json").read_text())["0426-traj5"]
    assert summary["pairs_measured"] > 8  # TDoA3: many pairs, not a ring
    assert not summary["diverged"]
    # Real data (NLOS, biases, noise above the bound's 0.1 m) stays above the LOS bound.
    assert 0.0 < summary["bound_mean_rmse_m"] < summary["rmse_motion_m"]
    for produced in ("report.json", "trajectory.png", "estimate"):
        assert (tmp_path / "0426-traj5" / produced).exists()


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
