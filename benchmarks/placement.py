"""Placement benchmark: heatmap speed, the optimizer's answer over seeds, its time and quality.

    source env.sh && python benchmarks/placement.py [--output out/benchmarks/placement.json]

Figures (targets from issues 4 and 20):
- heatmap of a 25 m × 10 m floor at 0.1 m (25,000 cells), 16 anchors, 20 obstacles: ≤ 0.5 s;
- with the defaults, seeds 0–9: cafeteria/hallway for a 20 cm mean bound over its trajectory
  (10 anchors, ≤ 0.5% above the best layout known, 0.1593 m, ≤ 15 s each on 2 cores) and the
  staircase for 15 cm (12 anchors; best known 0.1483 m); the whole `placement optimize`
  command's wall time once;
- the design for all five cafeteria/hallway routes (every route within 20 cm);
- the bound against the number of pairs down to 10 cm, and the UTIL 0426 constellation's
  mean bound in its arena (system paper: 12 cm for an 8-anchor tripod constellation).
The machine may be shared: the load average before and after is recorded with the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import statistics
import subprocess
import tempfile
import time

import numpy as np

from uwb_common.core.anchors import load_anchors
from uwb_placement.core.bound import evaluate_bound, summarise
from uwb_placement.core.environment import load_environment, parse_environment
from uwb_placement.core.heatmap import compute_heatmap
from uwb_placement.core.links import tag_link_stats
from uwb_placement.core.optimizer import OptimizerSettings, optimize_placement
from uwb_placement.core.pairs import pair_indices, pairs_for
from uwb_placement.core.search_pool import available_cores

ROOT = pathlib.Path(__file__).resolve().parents[1]
ENVIRONMENTS = ROOT / "config" / "environments"
MATERIALS = ("metal", "wood_shelf", "wooden_cabinet", "plastic")
SEEDS = range(10)
# The best layouts known (issue 20: random-restart BCM, simulated annealing, differential
# evolution and dual annealing, 2 min each, on the same objective).
BEST_KNOWN_M = {("cafeteria_hallway", 0.20): 0.1593, ("staircase", 0.15): 0.1483}


def cluttered_floor(obstacles: int = 20, seed: int = 0):
    """A 25 × 10 × 3 m floor with `obstacles` furniture boxes of mixed materials."""
    rng = np.random.default_rng(seed)
    boxes = []
    for k in range(obstacles):
        centre, size = rng.uniform((1.5, 1.5), (23.5, 8.5)), rng.uniform(0.4, 1.6, 2)
        boxes.append({"name": f"obstacle_{k}", "center": [*map(float, centre), 0.9], "size": [*map(float, size), 1.8],
                      "yaw_deg": float(rng.uniform(0, 90)), "material": MATERIALS[k % len(MATERIALS)]})
    return parse_environment({
        "name": "cluttered_floor", "rooms": [{"name": "floor", "min": [0, 0, 0], "max": [25, 10, 3]}],
        "obstacles": boxes, "samples": {"centre": {"kind": "points", "points": [[12.5, 5.0, 1.5]]}},
    }, "benchmark:cluttered_floor")


def heatmap_benchmark(repeats: int = 5) -> dict:
    environment = cluttered_floor()
    xs = np.linspace(0.1, 24.9, 8)
    # Anchor 2k on the south wall, 2k + 1 across the floor on the north wall, heights alternating.
    anchors = np.array([[x, y, z] for k, x in enumerate(xs)
                        for y, z in (((0.1, 0.4), (9.9, 2.8)) if k % 2 else ((0.1, 2.8), (9.9, 0.4)))])
    pairs = pair_indices(pairs_for("disjoint", range(16)), range(16))
    times_s = []
    for _ in range(repeats):
        started = time.perf_counter()
        heatmap = compute_heatmap(environment, anchors, pairs, 0.1, 1.5, 0.1)
        times_s.append(time.perf_counter() - started)
    return {"cells": int(heatmap.rmse_m.size), "anchors": len(anchors), "obstacles": len(environment.obstructions),
            "best_s": min(times_s), "median_s": statistics.median(times_s), "target_s": 0.5,
            "meets_target": min(times_s) <= 0.5, **heatmap.summary()}


def optimization_benchmark(name: str, target_m: float, seed: int = 0, samples: str | None = None) -> dict:
    environment = load_environment(ENVIRONMENTS / f"{name}.yaml")
    selection = environment.selection(samples)
    started = time.perf_counter()
    result = optimize_placement(environment, selection, OptimizerSettings(target_rmse_m=target_m, seed=seed))
    elapsed_s = time.perf_counter() - started
    # How much the obstacles matter to the result: anchor–tag links of the layout that are NLOS.
    tag_links = tag_link_stats(environment, selection.points_m, result.positions_m)
    best_known_m = BEST_KNOWN_M.get((name, target_m))
    return {
        "environment": environment.name, "samples": selection.describe(), "points": len(selection.points_m),
        "target_rmse_m": target_m, "seed": seed, "workers": result.workers,
        "nlos_tag_links": int((tag_links.excess_delay_m > 0).sum()), "tag_links": int(tag_links.excess_delay_m.size),
        "time_s": elapsed_s, "target_met": result.target_met, "budget_exhausted": result.budget_exhausted,
        "anchors": len(result.positions_m), "pairs_needed": len(result.pairs) if result.target_met else None,
        "mean_rmse_m": result.objective_m, "set_mean_rmse_m": dict(zip(selection.names, result.set_means_m,
                                                                       strict=True)),
        "above_best_known_percent": None if best_known_m is None else 100.0 * (result.objective_m / best_known_m - 1),
        "floor_rmse_m": result.floor_m, "searches_near_best": result.history[-1].spread.near_best,
        "searches": result.history[-1].spread.searches,
        "baseline_corners_midpoints_rmse_m": result.baseline_objective_m,
        "improvement_vs_baseline_percent": 100.0 * (1.0 - result.objective_m / result.baseline_objective_m),
        "bound_vs_pairs": [{"pairs": s.pairs, "anchors": s.anchors, "mean_rmse_m": s.objective_m,
                            "baseline_rmse_m": s.baseline_objective_m,
                            "improvement_percent": 100.0 * (1.0 - s.objective_m / s.baseline_objective_m)}
                           for s in result.history],
    }


def seeds_benchmark(name: str, target_m: float) -> dict:
    runs = [optimization_benchmark(name, target_m, seed) for seed in SEEDS]
    return {"runs": runs, "anchors": sorted({run["anchors"] for run in runs}),
            "worst_above_best_known_percent": max(run["above_best_known_percent"] for run in runs),
            "slowest_s": max(run["time_s"] for run in runs)}


def command_time_s() -> float:
    """Wall time of the whole `placement optimize` command (interpreter start, workers, outputs)."""
    with tempfile.TemporaryDirectory() as directory:
        started = time.perf_counter()
        subprocess.run([str(ROOT / "install" / "uwb_placement" / "lib" / "uwb_placement" / "placement"), "optimize",
                        "--environment", str(ENVIRONMENTS / "cafeteria_hallway.yaml"), "--output",
                        f"{directory}/anchors.yaml", "--report", f"{directory}/report.json"],
                       check=True, capture_output=True)
        return time.perf_counter() - started


def util_constellation() -> dict:
    environment = load_environment(ENVIRONMENTS / "util_arena.yaml")
    constellation = load_anchors(ROOT / "config" / "anchors" / "util_0426.yaml")
    figures = {}
    for kind in ("ring", "all"):
        pairs = pair_indices(pairs_for(kind, constellation.ids), constellation.ids)
        summary = summarise(evaluate_bound(environment, environment.samples(), constellation.positions_m, pairs, 0.1))
        figures[f"{kind}_mean_rmse_m"] = summary["mean_rmse_m"]
    return {"environment": environment.name, "samples": "flight_space grid at 1.5 m", **figures}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--output", type=pathlib.Path, default=ROOT / "out" / "benchmarks" / "placement.json")
    arguments = parser.parse_args()
    load_before = os.getloadavg()
    report = {
        "machine": {"cpus": os.cpu_count(), "cores_used": available_cores(), "python": platform.python_version(),
                    "numpy": np.__version__, "load_average_before": load_before},
        "heatmap_25x10m_0.1m": heatmap_benchmark(),
        "cafeteria_hallway_20cm_seeds": seeds_benchmark("cafeteria_hallway", 0.20),
        "staircase_15cm_seeds": seeds_benchmark("staircase", 0.15),
        "placement_optimize_command_s": command_time_s(),
        "cafeteria_hallway_all_routes_20cm": optimization_benchmark("cafeteria_hallway", 0.20, samples="all_routes"),
        "cafeteria_hallway_10cm": optimization_benchmark("cafeteria_hallway", 0.10),
        "util_0426_constellation": util_constellation(),
    }
    report["machine"]["load_average_after"] = os.getloadavg()
    arguments.output.parent.mkdir(parents=True, exist_ok=True)
    arguments.output.write_text(json.dumps(report, indent=2) + "\n")
    heat = report["heatmap_25x10m_0.1m"]
    print(f"load average before {load_before}, after {report['machine']['load_average_after']} "
          f"({os.cpu_count()} CPUs)")
    print(f"heatmap {heat['cells']} cells, {heat['anchors']} anchors, {heat['obstacles']} obstacles: "
          f"best {heat['best_s']:.3f} s, median {heat['median_s']:.3f} s (target ≤ 0.5 s)")
    for key, title in (("cafeteria_hallway_20cm_seeds", "cafeteria/hallway, 20 cm"),
                       ("staircase_15cm_seeds", "staircase, 15 cm")):
        table = report[key]
        print(f"{title}, defaults, on {table['runs'][0]['workers']} worker(s): seed, anchors, mean bound, above the "
              "best known, searches near the best, time")
        for run in table["runs"]:
            print(f"  {run['seed']}  {run['anchors']:2d}  {run['mean_rmse_m']:.4f} m  "
                  f"{run['above_best_known_percent']:+.2f}%  {run['searches_near_best']}/{run['searches']}  "
                  f"{run['time_s']:.1f} s")
        print(f"  anchors {table['anchors']}, worst {table['worst_above_best_known_percent']:+.2f}% above the best "
              f"known, slowest {table['slowest_s']:.1f} s")
    print(f"placement optimize (cafeteria/hallway, defaults), the whole command: "
          f"{report['placement_optimize_command_s']:.1f} s")
    routes = report["cafeteria_hallway_all_routes_20cm"]
    sets = ", ".join(f"{name} {value:.3f} m" for name, value in routes["set_mean_rmse_m"].items())
    print(f"cafeteria/hallway, all five routes at 20 cm: {routes['anchors']} anchors in {routes['time_s']:.1f} s, "
          f"met={routes['target_met']}; per route {sets}")
    curve = report["cafeteria_hallway_10cm"]
    print(f"cafeteria/hallway, 10 cm target: {curve['time_s']:.2f} s, met={curve['target_met']}; bound vs pairs:")
    for step in curve["bound_vs_pairs"]:
        print(f"  {step['pairs']:2d} pairs: {step['mean_rmse_m']:.3f} m "
              f"(corners and midpoints {step['baseline_rmse_m']:.3f} m, {step['improvement_percent']:.0f}% better)")
    util = report["util_0426_constellation"]
    print(f"UTIL 0426 constellation in its arena: ring {util['ring_mean_rmse_m']:.3f} m, "
          f"all pairs {util['all_mean_rmse_m']:.3f} m")
    print(f"written to {arguments.output}")


if __name__ == "__main__":
    main()
