"""The main job (scripts/run.sh → scripts/evaluate_system.py): its frame. A user's mistake is one
line and exit 2; a flight that cannot be played fails alone, reported, exit 1. (A flight played
and judged end to end: test_live_flight.py.)"""

import json
import pathlib
import subprocess
import sys

SCRIPT = pathlib.Path(__file__).resolve().parents[1] / "scripts" / "evaluate_system.py"


def run_main_job(*arguments):
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, arguments)], capture_output=True, text=True,
                          timeout=120)


def test_a_missing_data_folder_is_named_in_one_line(tmp_path):
    result = run_main_job("--data-dir", tmp_path / "absent", "--output-dir", tmp_path / "out")
    assert result.returncode == 2
    assert "absent" in result.stderr and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_a_zero_rate_is_refused(tmp_path):
    result = run_main_job("--rate", "0", "--output-dir", tmp_path / "out")
    assert result.returncode == 2 and "--rate" in result.stderr and "Traceback" not in result.stderr


def test_a_damaged_flight_is_reported_failed_with_status_1(tmp_path, util_data_dir):
    data = tmp_path / "data"
    data.mkdir()
    (data / "anchors_0426.yaml").write_text((util_data_dir / "anchors_0426.yaml").read_text())
    (data / "0426-traj5.bag").write_bytes(b"#ROSBAG V2.0\n" + bytes(64))
    result = run_main_job("--data-dir", data, "--output-dir", tmp_path / "out", "--flights", "0426-traj5",
                          "--parts", "util")
    assert result.returncode == 1, result.stdout + result.stderr
    assert "[1/4] UTIL flights through the live graph: 0426-traj5   failed: cannot read" in result.stdout
    assert "Traceback" not in result.stderr and "0426-traj5" in result.stderr.splitlines()[-1]
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert "error" in summary["UTIL flights through the live graph"]["0426-traj5"]
    report = json.loads((tmp_path / "out" / "report" / "report.json").read_text())
    assert [failure.split(":")[:2] for failure in report["failures"]] == [
        ["UTIL flights through the live graph", " 0426-traj5"]]
