"""How config/eskf.yaml was chosen, and whether the choice holds for a flight it never saw.

    source env.sh && python benchmarks/eskf_tuning.py [--json out/benchmarks/eskf_tuning.json]

Replays every shipped UTIL flight (both days, each with its day's anchor survey) with each
point of a grid over the vehicle's and the TDOA's error models (the shipped config/eskf.yaml
with the grid's values set), and picks one parameter set for all flights. Among the points
under which no flight diverges or is re-initialised more than once (when none: those with the
fewest such flights), the one that keeps the most flights inside all their targets (motion
RMSE ≤ 0.32 m, ≥ 85% of motion-span errors inside the 95% bound, mean NIS of full-weight
updates in [0.7, 1.3]), then the lowest mean motion-span RMSE. The hard requirements come
first: counted alone, a flight at 1.9 m weighs as little as one at 0.33 m, and that rule once
picked a point that made 0425 diverge.
Leave-one-day-out: the point one day's flights alone would have picked, and what it gives
on the other day's, both ways. Prints and writes JSON.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import multiprocessing
import pathlib
import sys

from util_flights import DATA_DIR, FLIGHTS, FLIGHTS_BY_DAY, REPO_ROOT, anchors_path

from uwb_bag.reader import UTIL_LAYOUT
from uwb_common.core.anchors import load_anchors
from uwb_eskf.offline import load_config, replay

# Over the rectification states (0: none) and the TDOA error model: its white noise and its
# per-anchor NLOS biases (stationary std, time constant). The IMU noise, the accelerometer bias
# prior and the robust thresholds were chosen by earlier grids (2026-12-24, rectification 0.5:
# a prior std of 0.5 instead of 0.2, or a noise density of 0.1 instead of 0.06, raised a day's
# mean motion RMSE by at most 0.005 m, both together by 0.019 m; rectification priors of 1 and
# 2 changed it by at most 0.011 m) and are left at the file's.
GRID = {
    "accel_rectification_std": (0.0, 0.5),
    "anchor_bias_std_m": (0.2, 0.22, 0.25),
    "anchor_bias_time_constant_s": (2.0, 3.0, 5.0),
    "tdoa_std_m": (0.06, 0.08),
}
NIS_BAND = (0.7, 1.3)


def score(task: tuple[pathlib.Path, pathlib.Path, dict, str]) -> tuple[str, str, dict]:
    data_dir, params, point, flight = task
    config = dataclasses.replace(load_config(params), **point)
    report, _, _ = replay([data_dir / f"{flight}.bag"], load_anchors(anchors_path(data_dir, flight)), config,
                          UTIL_LAYOUT, None, 100.0, "base_link")
    return json.dumps(point, sort_keys=True), flight, {
        "rmse_motion_m": report["rmse_motion_m"], "rmse_whole_m": report["rmse_m"], "diverged": report["diverged"],
        "recoveries": len(report["recovery_events"]),
        "share_inside_95": report["position_nees"]["fraction_within_95"],
        "nis_full_weight": report["nis"]["mean_full_weight"]}


def held(figures: dict) -> bool:
    """Neither diverged nor re-initialised more than once (the hard requirements)."""
    return not figures["diverged"] and figures["recoveries"] <= 1


def within_targets(figures: dict) -> bool:
    return (held(figures) and figures["rmse_motion_m"] <= 0.32 and figures["share_inside_95"] >= 0.85
            and NIS_BAND[0] <= figures["nis_full_weight"] <= NIS_BAND[1])


def pick(results: dict[str, dict[str, dict]], flights) -> str:
    """The point under which the most of `flights` held, then the most were within their
    targets, then the lowest mean motion RMSE."""
    def key(point: str):
        figures = [results[point][flight] for flight in flights]
        return (-sum(map(held, figures)), -sum(map(within_targets, figures)),
                sum(f["rmse_motion_m"] for f in figures) / len(figures))

    return min(results, key=key)


def mean_motion_m(results: dict[str, dict[str, dict]], point: str, flights) -> float:
    return sum(results[point][flight]["rmse_motion_m"] for flight in flights) / len(flights)


def describe(results: dict[str, dict[str, dict]], point: str, flights) -> str:
    figures = [results[point][flight] for flight in flights]
    whole_m = sum(f["rmse_whole_m"] for f in figures) / len(figures)
    return (f"mean motion {mean_motion_m(results, point, flights):.3f} m, worst "
            f"{max(f['rmse_motion_m'] for f in figures):.3f} m, whole {whole_m:.3f} m, "
            f"{sum(map(within_targets, figures))}/{len(figures)} within targets, "
            f"{sum(f['recoveries'] for f in figures)} re-initialisations")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data-dir", type=pathlib.Path, default=DATA_DIR)
    parser.add_argument("--params", type=pathlib.Path, default=REPO_ROOT / "config" / "eskf.yaml")
    parser.add_argument("--json", type=pathlib.Path, default=REPO_ROOT / "out" / "benchmarks" / "eskf_tuning.json")
    arguments = parser.parse_args(argv)
    points = [dict(zip(GRID, values, strict=True)) for values in itertools.product(*GRID.values())]
    tasks = [(arguments.data_dir, arguments.params, point, flight) for point in points for flight in FLIGHTS]
    results: dict[str, dict[str, dict]] = {}
    with multiprocessing.Pool() as pool:
        for point, flight, figures in pool.imap_unordered(score, tasks):
            results.setdefault(point, {})[flight] = figures
    chosen = pick(results, FLIGHTS)
    print(f"{len(points)} points × {len(FLIGHTS)} flights; chosen for all flights: {chosen}")
    for day, flights in FLIGHTS_BY_DAY.items():
        print(f"  on {day}: {describe(results, chosen, flights)}")
    leave_one_day_out = {}
    for tuned_on, flights in FLIGHTS_BY_DAY.items():
        held_out = [flight for flight in FLIGHTS if flight not in flights]
        point = pick(results, flights)
        leave_one_day_out[tuned_on] = {
            "point": json.loads(point), "same_as_chosen": point == chosen,
            "tuned_on_mean_motion_m": mean_motion_m(results, point, flights),
            "held_out_mean_motion_m": mean_motion_m(results, point, held_out),
            "held_out": {flight: results[point][flight] for flight in held_out}}
        print(f"tuned on {tuned_on} alone: {'the same point' if point == chosen else point}\n"
              f"  on its own flights: {describe(results, point, flights)}\n"
              f"  on the other day's: {describe(results, point, held_out)}")
    document = {"grid": GRID, "chosen": json.loads(chosen), "chosen_figures": results[chosen],
                "leave_one_day_out": leave_one_day_out, "results": {point: results[point] for point in results}}
    arguments.json.parent.mkdir(parents=True, exist_ok=True)
    arguments.json.write_text(json.dumps(document, indent=2) + "\n")
    print(f"written {arguments.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
