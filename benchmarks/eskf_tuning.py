"""How config/eskf.yaml was chosen, and whether the choice holds for a flight it never saw.

    source env.sh && python benchmarks/eskf_tuning.py [--json out/benchmarks/eskf_tuning.json]

Replays every shipped UTIL flight with each point of a grid over the noise model (the
shipped config/eskf.yaml with the grid's values set), and picks one parameter set for all
flights: the lowest mean motion-span RMSE among the points that keep every flight inside
its targets (motion RMSE ≤ 0.30 m, ≥ 85% of errors inside the 95% bound, mean NIS of
full-weight updates in [0.7, 1.3]). Leave-one-out: for each flight, the point the other
seven would have picked and what it gives on the held-out flight. Prints and writes JSON.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import multiprocessing
import pathlib
import sys

from uwb_common.core.anchors import load_anchors
from uwb_eskf.bag_io import UTIL_LAYOUT
from uwb_eskf.replay import load_config, replay

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
FLIGHTS = ("0426-traj1", "0426-traj2", "0426-traj3", "0426-traj5", "0426-traj6", "0426-traj9", "0426-traj13",
           "0426-traj14")
GRID = {
    "accel_noise_density": (0.06, 0.08, 0.12),
    "tdoa_std_m": (0.08, 0.1),
    "anchor_bias_std_m": (0.2, 0.25),
    "anchor_bias_time_constant_s": (2.0, 5.0),
    "tdoa_full_weight_threshold": (2.5, 3.0),
}
NIS_BAND = (0.7, 1.3)


def score(task: tuple[pathlib.Path, pathlib.Path, dict, str]) -> tuple[str, str, dict]:
    data_dir, params, point, flight = task
    config = dataclasses.replace(load_config(params), **point)
    report, _, _ = replay([data_dir / f"{flight}.bag"], load_anchors(data_dir / "anchors_0426.yaml"), config,
                          UTIL_LAYOUT, None, 100.0, "base_link")
    return json.dumps(point, sort_keys=True), flight, {
        "rmse_motion_m": report["rmse_motion_m"], "rmse_whole_m": report["rmse_m"],
        "share_inside_95": report["position_nees"]["fraction_within_95"],
        "nis_full_weight": report["nis"]["mean_full_weight"]}


def within_targets(figures: dict) -> bool:
    return (figures["rmse_motion_m"] <= 0.30 and figures["share_inside_95"] >= 0.85
            and NIS_BAND[0] <= figures["nis_full_weight"] <= NIS_BAND[1])


def pick(results: dict[str, dict[str, dict]], flights) -> str:
    """The point with the lowest mean motion RMSE over `flights` among those keeping every one
    of them within its targets (when none does: the one keeping the most, then the lowest RMSE)."""
    def key(point: str):
        figures = [results[point][flight] for flight in flights]
        return (-sum(map(within_targets, figures)), sum(f["rmse_motion_m"] for f in figures) / len(figures))

    return min(results, key=key)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data-dir", type=pathlib.Path, default=REPO_ROOT.parent / "shared" / "data" / "util")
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
    leave_one_out = {}
    for held_out in FLIGHTS:
        others = [flight for flight in FLIGHTS if flight != held_out]
        point = pick(results, others)
        figures = results[point][held_out]
        leave_one_out[held_out] = {"point": json.loads(point), "same_as_chosen": point == chosen, **figures,
                                   "within_targets": within_targets(figures)}
        print(f"  without {held_out:12s}: {'the same point' if point == chosen else point}; on {held_out}: "
              f"motion {figures['rmse_motion_m']:.3f} m, whole {figures['rmse_whole_m']:.3f} m, inside 95% "
              f"{figures['share_inside_95']:.0%}, NIS {figures['nis_full_weight']:.2f}")
    document = {"grid": GRID, "chosen": json.loads(chosen), "chosen_figures": results[chosen],
                "leave_one_out": leave_one_out, "results": {point: results[point] for point in results}}
    arguments.json.parent.mkdir(parents=True, exist_ok=True)
    arguments.json.write_text(json.dumps(document, indent=2) + "\n")
    print(f"held-out flights within their targets: {sum(v['within_targets'] for v in leave_one_out.values())}"
          f"/{len(FLIGHTS)}; written {arguments.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
