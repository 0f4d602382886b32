"""Benchmark of the uwb_eskf replay on every shipped UTIL flight: accuracy, consistency, speed.

Both days (2021-04-26 and 2021-04-25), each flight with its day's anchor survey.

    source env.sh && python benchmarks/eskf_replay.py [--repeats 3] [--json out/benchmarks/eskf_replay.json]

One parameter set (config/eskf.yaml) for all flights, no truth used by the estimator. Per
flight: motion-span RMSE, whole-flight RMSE (from initialisation, take-off and landing
included), p95, the share of motion-span position errors inside the 95% bound of the
published covariance, the mean NIS of the updates fused at full weight, the longest
stretch in tracking without a fused TDOA while four or more pairs arrived (with its cause),
the recoveries with their causes; the installed `replay` timed as a whole process
(interpreter start to exit, best of `--repeats`) and the filter alone in IMU steps/s. The
machine's load average is recorded because the development machines are shared.

`--baseline WORKSPACE` (another checkout of this project, set up: `workspaces.py`) times that
workspace's installed `replay` too, alternately with this one's on each flight.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import subprocess
import sys
import tempfile
import time

from util_flights import DATA_DIR, FLIGHTS, FLIGHTS_BY_DAY, REPO_ROOT, anchors_path
from workspaces import Workspace

from uwb_bag.reader import UTIL_LAYOUT, read_flight
from uwb_common.core.anchors import load_anchors
from uwb_common.testing import executable_path
from uwb_eskf.core.estimator import UwbImuEstimator
from uwb_eskf.offline import load_config, replay, run_estimator

TARGETS = {"rmse_motion_m_max": 0.32, "rmse_motion_m_mean_per_day": 0.25, "rmse_whole_m_mean": 0.32,
           "share_inside_95_min": 0.85, "nis_full_weight_band": (0.7, 1.3), "longest_unfused_s_max": 0.5,
           "realtime_factor_min": 20.0, "filter_imu_steps_per_s_min": 40_000}
OUTPUT_RATE_HZ = 100.0


def process_time_s(bag: pathlib.Path, anchors_path: pathlib.Path, params: pathlib.Path,
                   workspace: Workspace | None = None) -> float:
    """Wall time of the installed replay on `bag`, from process start to exit: this workspace's,
    or `workspace`'s (with its copy of `params`)."""
    replay_path, environment = executable_path("uwb_eskf", "replay"), None
    if workspace is not None:
        replay_path, environment, params = (workspace.executable("uwb_eskf", "replay"), workspace.environment(),
                                            workspace.config(params))
    with tempfile.TemporaryDirectory() as scratch:
        start = time.perf_counter()
        run = subprocess.run([str(replay_path), str(bag), "--profile", "util", "--anchors", str(anchors_path),
                              "--params", str(params), "--output", f"{scratch}/estimate", "--report",
                              f"{scratch}/report.json"], capture_output=True, text=True, env=environment)
        elapsed_s = time.perf_counter() - start
    if run.returncode != 0:
        raise SystemExit(f"{replay_path} failed on {bag.name}: {run.stderr.strip()}")
    return elapsed_s


def benchmark_flight(bag: pathlib.Path, anchors_path: pathlib.Path, params: pathlib.Path, repeats: int,
                     baseline: Workspace | None) -> dict:
    anchors, config = load_anchors(anchors_path), load_config(params)
    report, _, _ = replay([bag], anchors, config, UTIL_LAYOUT, None, OUTPUT_RATE_HZ, "base_link")
    process_times_s, baseline_times_s = [], []
    for _ in range(repeats):  # alternately, so that a change in the machine's load meets both
        process_times_s.append(process_time_s(bag, anchors_path, params))
        if baseline is not None:
            baseline_times_s.append(process_time_s(bag, anchors_path, params, baseline))
    flight = read_flight([bag], UTIL_LAYOUT)
    filter_times_s = []
    for _ in range(repeats):
        estimator = UwbImuEstimator(config, anchors)
        start = time.perf_counter()
        run_estimator(flight, estimator, OUTPUT_RATE_HZ)
        filter_times_s.append(time.perf_counter() - start)
    side_by_side = {} if baseline is None else {
        "baseline_process_wall_time_s": min(baseline_times_s), "baseline_process_wall_times_s_all": baseline_times_s,
        "process_speedup_over_baseline": min(baseline_times_s) / min(process_times_s)}
    return {
        **side_by_side,
        "rmse_motion_m": report["rmse_motion_m"],
        "rmse_whole_m": report["rmse_m"],
        "p95_error_m": report["p95_error_m"],
        "max_error_motion_m": report["max_error_motion_m"],
        "diverged": report["diverged"],
        "share_inside_95": report["position_nees"]["fraction_within_95"],
        "position_nees": report["position_nees"],
        "nis": report["nis"],
        "longest_unfused": report["longest_unfused"],
        "recovery_events": report["recovery_events"],
        "initialised_at_s": report["initialised_at_s"],
        "n_imu": report["n_imu"],
        "n_tdoa": report["n_tdoa"],
        "n_tdoa_full_weight": report["n_tdoa_full_weight"],
        "n_tdoa_rejected": report["n_tdoa_rejected"],
        "zero_velocity_updates": report["zero_velocity_updates"],
        "duration_s": report["duration_s"],
        "process_wall_time_s": min(process_times_s),
        "process_wall_times_s_all": process_times_s,
        "realtime_factor": report["duration_s"] / min(process_times_s),
        "filter_imu_steps_per_s": report["n_imu"] / min(filter_times_s),
        "filter_times_s_all": filter_times_s,
    }


def verdict(figures: dict) -> dict[str, bool]:
    low, high = TARGETS["nis_full_weight_band"]
    unfused = figures["longest_unfused"]
    return {
        "rmse_motion": figures["rmse_motion_m"] <= TARGETS["rmse_motion_m_max"],
        "no_divergence": not figures["diverged"],
        "at_most_one_recovery": len(figures["recovery_events"]) <= 1,
        "share_inside_95": figures["share_inside_95"] >= TARGETS["share_inside_95_min"],
        "nis_full_weight": low <= figures["nis"]["mean_full_weight"] <= high,
        "longest_unfused": unfused is None or unfused["duration_s"] <= TARGETS["longest_unfused_s_max"],
        "realtime_factor": figures["realtime_factor"] >= TARGETS["realtime_factor_min"],
        "filter_speed": figures["filter_imu_steps_per_s"] >= TARGETS["filter_imu_steps_per_s_min"],
    }


TABLE_HEADER = ("flight       RMSE motion  RMSE whole     p95  in 95%  NIS full  longest unfused  recoveries  at rest"
                "  real time  filter steps/s")


def table_row(name: str, figures: dict) -> str:
    unfused = figures["longest_unfused"]
    unfused_text = "-" if unfused is None else f"{unfused['duration_s']:.2f} s"
    return (f"{name:<12} {figures['rmse_motion_m']:>9.3f} m {figures['rmse_whole_m']:>8.3f} m"
            f" {figures['p95_error_m']:>5.3f} m {figures['share_inside_95']:>6.0%}"
            f" {figures['nis']['mean_full_weight']:>9.2f}"
            f" {unfused_text:>16} {len(figures['recovery_events']):>11} {figures['zero_velocity_updates']:>8}"
            f" {figures['realtime_factor']:>9.0f}x"
            f" {figures['filter_imu_steps_per_s']:>15,.0f}"
            + (f"  {figures['process_speedup_over_baseline']:.2f}× baseline's process"
               if "process_speedup_over_baseline" in figures else ""))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data-dir", type=pathlib.Path, default=DATA_DIR)
    parser.add_argument("--params", type=pathlib.Path, default=REPO_ROOT / "config" / "eskf.yaml",
                        help="a baseline reads its own file of the same path in its workspace")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", type=pathlib.Path, default=REPO_ROOT / "out" / "benchmarks" / "eskf_replay.json")
    parser.add_argument("--baseline", type=pathlib.Path, metavar="WORKSPACE",
                        help="another checkout, set up, whose installed replay is timed beside this one's")
    arguments = parser.parse_args(argv)
    arguments.params = arguments.params.resolve()
    baseline = None if arguments.baseline is None else Workspace(arguments.baseline)
    load_before = os.getloadavg()
    results = {}
    print(TABLE_HEADER)
    for name in FLIGHTS:
        figures = benchmark_flight(arguments.data_dir / f"{name}.bag", anchors_path(arguments.data_dir, name),
                                   arguments.params, arguments.repeats, baseline)
        figures["meets_target"] = verdict(figures)
        results[name] = figures
        print(table_row(name, figures), flush=True)
        for event in figures["recovery_events"]:
            print(f"    at {event['time_s']:.2f} s {event['cause']}: {event['action']}")
    motion = [figures["rmse_motion_m"] for figures in results.values()]
    whole = [figures["rmse_whole_m"] for figures in results.values()]
    per_day = {day: sum(results[name]["rmse_motion_m"] for name in flights) / len(flights)
               for day, flights in FLIGHTS_BY_DAY.items()}
    summary = {"rmse_motion_m_mean": sum(motion) / len(motion), "rmse_motion_m_max": max(motion),
               "rmse_motion_m_mean_per_day": per_day, "rmse_whole_m_mean": sum(whole) / len(whole)}
    summary_met = (max(per_day.values()) <= TARGETS["rmse_motion_m_mean_per_day"]
                   and summary["rmse_whole_m_mean"] <= TARGETS["rmse_whole_m_mean"])
    document = {
        "flights": results, "summary": summary, "targets": TARGETS,
        "all_targets_met": summary_met and all(all(f["meets_target"].values()) for f in results.values()),
        "params": str(arguments.params), "repeats": arguments.repeats,
        "baseline": None if baseline is None else baseline.described(),
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(), "cpu_count": os.cpu_count(), "python": sys.version.split()[0],
        "platform": platform.platform(),
    }
    arguments.json.parent.mkdir(parents=True, exist_ok=True)
    arguments.json.write_text(json.dumps(document, indent=2) + "\n")
    print("mean RMSE motion per day: " + ", ".join(f"{day} {value:.3f} m" for day, value in per_day.items()))
    print(f"mean RMSE motion {summary['rmse_motion_m_mean']:.3f} m (worst {summary['rmse_motion_m_max']:.3f} m), "
          f"mean RMSE whole {summary['rmse_whole_m_mean']:.3f} m; load average before {load_before}, after "
          f"{document['load_average_after']}; all targets met: {document['all_targets_met']}; written {arguments.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
