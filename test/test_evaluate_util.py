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
