"""The installed `placement` executable: evaluate and optimize write usable files."""

import json
import os
import signal
import subprocess
import time

import psutil
import pytest

from uwb_common.core.anchors import load_anchors
from uwb_common.testing import executable_path


def run_placement(*arguments):
    return subprocess.run([str(executable_path("uwb_placement", "placement")), *map(str, arguments)],
                          capture_output=True, text=True, timeout=120)


def test_evaluate_writes_report_and_png(tmp_path, environments_dir, util_data_dir):
    report, png = tmp_path / "report.json", tmp_path / "heatmap.png"
    result = run_placement("evaluate", "--environment", environments_dir / "util_arena.yaml",
                           "--anchors", util_data_dir / "anchors_0426.yaml", "--pairs", "ring", "--resolution", "0.25",
                           "--region=-3,4,-4.3,3.7", "--report", report, "--png", png)
    assert result.returncode == 0, result.stderr
    data = json.loads(report.read_text())
    assert 0.05 < data["mean_rmse_m"] < 0.2
    assert data["unobservable_cells"] == 0
    assert data["heatmap"]["cells"] == 28 * 32
    assert data["pairs"][-1] == [7, 0]
    assert png.stat().st_size > 1000


def test_optimize_writes_anchors_the_shared_loader_reads(tmp_path, environments_dir):
    output, report = tmp_path / "anchors.yaml", tmp_path / "report.json"
    result = run_placement("optimize", "--environment", environments_dir / "cafeteria_hallway.yaml",
                           "--target", "0.20", "--seed", "1", "--resolution", "0.5", "--output", output,
                           "--report", report)
    assert result.returncode == 0, result.stderr
    data = json.loads(report.read_text())
    constellation = load_anchors(output)
    assert len(constellation) == len(data["anchors"]) == 2 * data["pairs_needed"]
    assert data["target_met"] and data["mean_rmse_m"] <= 0.20
    assert data["improvement_vs_baseline_percent"] > 0
    assert data["bound_vs_pairs"][-1]["pairs"] == data["pairs_needed"]


def test_optimize_for_several_routes_reports_each_and_the_searches_spread(tmp_path, environments_dir):
    output, report = tmp_path / "anchors.yaml", tmp_path / "report.json"
    result = run_placement("optimize", "--environment", environments_dir / "cafeteria_hallway.yaml",
                           "--samples", "trajectory,cafeteria_loop:2", "--restarts", "1", "--resolution", "0.5",
                           "--output", output, "--report", report)
    assert result.returncode == 0, result.stderr
    data = json.loads(report.read_text())
    sets = data["samples"]["sets"]
    assert [(entry["name"], entry["weight"]) for entry in sets] == [("trajectory", pytest.approx(1 / 3)),
                                                                     ("cafeteria_loop", pytest.approx(2 / 3))]
    assert data["target_met"] and all(entry["mean_rmse_m"] <= 0.20 for entry in sets)
    searches = data["bound_vs_pairs"][-1]["searches"]
    assert searches["searches"] == 3 and searches["best_m"] == data["mean_rmse_m"]
    assert data["floor_rmse_m"] < data["mean_rmse_m"] and not data["budget_exhausted"]
    assert "searches within 0.5% of the best" in result.stderr and "mean bound per sample set" in result.stderr


@pytest.mark.parametrize(
    ("arguments", "message"),
    [(["--pairs", "0-9"], "names anchor 9"), (["--pairs", "ring", "--samples", "nowhere"], "no sample set 'nowhere'"),
     (["--pairs", "ring", "--resolution", "inf"], "must be a finite number, got 'inf'")],
)
def test_bad_input_exits_2_with_the_reason(tmp_path, environments_dir, util_data_dir, arguments, message):
    result = run_placement("evaluate", "--environment", environments_dir / "util_arena.yaml",
                           "--anchors", util_data_dir / "anchors_0426.yaml", *arguments,
                           "--report", tmp_path / "report.json")
    assert result.returncode == 2
    assert message in result.stderr


@pytest.mark.parametrize("sigma", ["1e200", "-1", "0", "nan", "abc"])
def test_a_sigma_outside_its_range_is_refused_naming_the_range(tmp_path, environments_dir, util_data_dir, sigma):
    result = run_placement("evaluate", "--environment", environments_dir / "util_arena.yaml",
                           "--anchors", util_data_dir / "anchors_0426.yaml", "--pairs", "ring", "--sigma", sigma,
                           "--report", tmp_path / "report.json")
    assert result.returncode == 2
    assert "--sigma" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "report.json").exists()


def test_pairs_that_observe_nothing_give_a_report_that_says_so(tmp_path, environments_dir, util_data_dir):
    result = run_placement("evaluate", "--environment", environments_dir / "util_arena.yaml",
                           "--anchors", util_data_dir / "anchors_0426.yaml", "--pairs", "0-1",
                           "--report", tmp_path / "report.json")
    assert result.returncode == 0, result.stderr
    assert "no point is observable with these pairs" in result.stdout
    assert json.loads((tmp_path / "report.json").read_text())["mean_rmse_m"] is None


def test_an_unwritable_png_is_refused_before_the_work_and_nothing_is_written(tmp_path, environments_dir,
                                                                              util_data_dir):
    (tmp_path / "file").write_text("not a directory")
    result = run_placement("evaluate", "--environment", environments_dir / "util_arena.yaml",
                           "--anchors", util_data_dir / "anchors_0426.yaml", "--pairs", "ring",
                           "--report", tmp_path / "report.json", "--png", tmp_path / "file" / "heatmap.png")
    assert result.returncode == 2
    assert "cannot write --png" in result.stderr and "Traceback" not in result.stderr
    assert sorted(path.name for path in tmp_path.iterdir()) == ["file"]


def fine_grid_environment(tmp_path, environments_dir, resolution_m):
    """The UTIL arena with its flight space sampled every `resolution_m`."""
    text = (environments_dir / "util_arena.yaml").read_text().replace("resolution_m: 0.25",
                                                                     f"resolution_m: {resolution_m}", 1)
    path = tmp_path / "fine_arena.yaml"
    path.write_text(text)
    return path


def test_an_optimization_too_large_for_the_memory_is_refused_before_it_starts(tmp_path, environments_dir):
    environment = fine_grid_environment(tmp_path, environments_dir, 0.0075)  # 933 × 1066 cells
    result = run_placement("optimize", "--environment", environment, "--max-memory-mb", "2000",
                           "--output", tmp_path / "anchors.yaml", "--report", tmp_path / "report.json")
    assert result.returncode == 2
    assert "needs ≈ " in result.stderr and "994,578 sample points × 618 mounting candidates" in result.stderr
    assert not list(tmp_path.glob("*.json")) and not (tmp_path / "anchors.yaml").exists()


@pytest.mark.parametrize("signal_number", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupted_optimization_exits_130_and_writes_nothing(tmp_path, environments_dir, signal_number):
    environment = fine_grid_environment(tmp_path, environments_dir, 0.05)  # 140 × 160 cells: minutes
    process = subprocess.Popen([str(executable_path("uwb_placement", "placement")), "optimize", "--environment",
                                str(environment), "--output", str(tmp_path / "anchors.yaml"), "--report",
                                str(tmp_path / "report.json")], stderr=subprocess.PIPE, text=True)
    assert "Ctrl-C stops it" in process.stderr.readline()
    process.send_signal(signal_number)
    assert process.wait(timeout=2) == 130
    assert "interrupted; nothing written" in process.stderr.read()
    assert sorted(path.name for path in tmp_path.iterdir()) == ["fine_arena.yaml"]


def test_ctrl_c_twice_to_the_whole_group_stops_the_search_and_its_workers(tmp_path, environments_dir):
    process = subprocess.Popen([str(executable_path("uwb_placement", "placement")), "optimize", "--environment",
                                str(environments_dir / "cafeteria_hallway.yaml"), "--samples", "all_routes",
                                "--workers", "2", "--output", str(tmp_path / "anchors.yaml"), "--report",
                                str(tmp_path / "report.json")], stderr=subprocess.PIPE, text=True,
                               start_new_session=True)
    assert "Ctrl-C stops it" in process.stderr.readline()
    deadline_s = time.monotonic() + 20
    while len(psutil.Process(process.pid).children()) < 3 and time.monotonic() < deadline_s:
        time.sleep(0.1)  # the two workers (and the resource tracker) are searching
    descendants = psutil.Process(process.pid).children(recursive=True)
    os.killpg(process.pid, signal.SIGINT)
    time.sleep(0.2)
    os.killpg(process.pid, signal.SIGINT)
    assert process.wait(timeout=2) == 130
    assert "interrupted; nothing written" in process.stderr.read()
    _, alive = psutil.wait_procs(descendants, timeout=1.0)
    running = [child for child in alive if child.status() != psutil.STATUS_ZOMBIE]  # exited, reaped by init later
    assert not running and not list(tmp_path.iterdir())
