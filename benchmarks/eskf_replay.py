"""Benchmark of the uwb_eskf replay on the four shipped UTIL flights: accuracy and speed.

    source env.sh && python benchmarks/eskf_replay.py [--repeats 3] [--json out/benchmarks/eskf_replay.json]

Per flight: rmse_motion_m, p95_error_m (motion span), rmse_m (whole flight after
initialisation), divergence, position NEES, replay wall time (bag decoding + filter + output
bag) and realtime factor, and the filter alone in IMU steps/s with its TDOA updates
interleaved (decoded data in memory, no output). Speed figures are the best of `--repeats`
runs (all runs are kept in the JSON); the machine's load average is recorded because the
development machines are shared.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import sys
import tempfile
import time

from uwb_common.core.anchors import load_anchors
from uwb_eskf.bag_io import UTIL_LAYOUT, read_flight
from uwb_eskf.core.estimator import UwbImuEstimator
from uwb_eskf.replay import load_config, replay, run_estimator

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
FLIGHTS = ("0426-traj1.bag", "0426-traj2.bag", "0426-traj5.bag", "0426-traj6.bag")
TARGETS = {"rmse_motion_m": 0.35, "p95_error_m": 0.7, "replay_wall_time_s": 3.0, "filter_imu_steps_per_s": 20_000}
OUTPUT_RATE_HZ = 100.0


def benchmark_flight(bag: pathlib.Path, anchors, config, repeats: int) -> dict:
    replays = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as scratch:
            report, _, _ = replay([bag], anchors, config, UTIL_LAYOUT, pathlib.Path(scratch) / "estimate",
                                  OUTPUT_RATE_HZ, "base_link")
        replays.append(report)
    flight = read_flight([bag], UTIL_LAYOUT)
    filter_times = []
    for _ in range(repeats):
        estimator = UwbImuEstimator(config, anchors)
        start = time.perf_counter()
        run_estimator(flight, estimator, OUTPUT_RATE_HZ)
        filter_times.append(time.perf_counter() - start)
    fastest = min(replays, key=lambda report: report["wall_time_s"])
    return {
        "rmse_motion_m": fastest["rmse_motion_m"],
        "p95_error_m": fastest["p95_error_m"],
        "rmse_m": fastest["rmse_m"],
        "max_error_motion_m": fastest["max_error_motion_m"],
        "diverged": fastest["diverged"],
        "position_nees": fastest["position_nees"],
        "nis": fastest["nis"],
        "initialised_at_s": fastest["initialised_at_s"],
        "n_imu": fastest["n_imu"],
        "n_tdoa": fastest["n_tdoa"],
        "n_tdoa_rejected": fastest["n_tdoa_rejected"],
        "recovery_events": len(fastest["recovery_events"]),
        "duration_s": fastest["duration_s"],
        "replay_wall_time_s": fastest["wall_time_s"],
        "replay_stage_times_s": fastest["stage_times_s"],
        "replay_wall_times_s_all": [report["wall_time_s"] for report in replays],
        "realtime_factor": fastest["realtime_factor"],
        "filter_imu_steps_per_s": fastest["n_imu"] / min(filter_times),
        "filter_times_s_all": filter_times,
    }


def verdict(figures: dict) -> dict[str, bool]:
    return {
        "rmse_motion_m": figures["rmse_motion_m"] <= TARGETS["rmse_motion_m"],
        "p95_error_m": figures["p95_error_m"] <= TARGETS["p95_error_m"],
        "no_divergence": not figures["diverged"],
        "replay_wall_time_s": figures["replay_wall_time_s"] <= TARGETS["replay_wall_time_s"],
        "filter_imu_steps_per_s": figures["filter_imu_steps_per_s"] >= TARGETS["filter_imu_steps_per_s"],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data-dir", type=pathlib.Path, default=REPO_ROOT.parent / "shared" / "data" / "util")
    parser.add_argument("--params", type=pathlib.Path, default=REPO_ROOT / "config" / "eskf.yaml")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", type=pathlib.Path, default=REPO_ROOT / "out" / "benchmarks" / "eskf_replay.json")
    arguments = parser.parse_args(argv)
    anchors = load_anchors(arguments.data_dir / "anchors_0426.yaml")
    config = load_config(arguments.params)
    load_before = os.getloadavg()
    results = {}
    for name in FLIGHTS:
        figures = benchmark_flight(arguments.data_dir / name, anchors, config, arguments.repeats)
        figures["meets_target"] = verdict(figures)
        results[name] = figures
        print(f"{name}: rmse_motion {figures['rmse_motion_m']:.3f} m, p95 {figures['p95_error_m']:.3f} m, "
              f"rmse {figures['rmse_m']:.3f} m, diverged {figures['diverged']}, "
              f"NEES mean {figures['position_nees']['mean']:.1f} (3 dof), "
              f"replay {figures['replay_wall_time_s']:.2f} s ({figures['realtime_factor']:.1f}x real time), "
              f"filter {figures['filter_imu_steps_per_s']:,.0f} IMU steps/s")
    document = {
        "flights": results,
        "targets": TARGETS,
        "all_targets_met": all(all(figures["meets_target"].values()) for figures in results.values()),
        "params": str(arguments.params),
        "repeats": arguments.repeats,
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(),
        "cpu_count": os.cpu_count(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
    }
    arguments.json.parent.mkdir(parents=True, exist_ok=True)
    arguments.json.write_text(json.dumps(document, indent=2) + "\n")
    print(f"load average before {load_before}, after {document['load_average_after']}; all targets met: "
          f"{document['all_targets_met']}; written {arguments.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
