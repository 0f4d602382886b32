"""The project's main job: localise the shipped UTIL flights with the ESKF and set the result
against the theoretical bound of the arena's anchor layout.

Per flight, into OUTPUT_DIR/<flight>/: the replay (bag → ESKF → MCAP estimate bag, JSON
report, plot), then the RMSE bound √M of the placement model along the true trajectory of
the motion span, for the anchor pairs the flight actually measured (the TDoA2 ring or the
TDoA3 pairs), with σ the estimator's own TDOA noise std (`tdoa_std_m` of --params), and the
ratio of the measured motion RMSE to the bound's RMS over the same span (the paper's comparison).
Prints one line per flight and writes OUTPUT_DIR/summary.json (with the mean ratio over flights).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import shutil
import sys
from collections import Counter

import numpy as np

from uwb_common.core.anchors import AnchorConstellation, load_anchors
from uwb_common.core.arguments import path_argument
from uwb_common.core.errors import ConfigurationError
from uwb_common.core.output_files import check_writable, write_text_atomically
from uwb_eskf.bag_io import UTIL_LAYOUT, BagError, Flight
from uwb_eskf.core.metrics import motion_span_s, truth_at
from uwb_eskf.plot import plot_replay
from uwb_eskf.replay import load_config, replay
from uwb_placement.core.bound import check_sigma, evaluate_bound, summarise
from uwb_placement.core.environment import load_environment
from uwb_placement.core.pairs import pair_indices

ROOT = pathlib.Path(__file__).resolve().parents[1]
FLIGHTS = ("0426-traj1", "0426-traj2", "0426-traj3", "0426-traj5", "0426-traj6", "0426-traj9", "0426-traj13",
           "0426-traj14")
BOUND_SAMPLE_PERIOD_S = 0.1
MIN_PAIR_SHARE = 0.2
OUTPUT_RATE_HZ = 100.0
EXIT_BAD_INPUT, EXIT_FLIGHT_FAILED = 2, 1


def _sigma(text: str) -> float:
    try:
        return check_sigma(float(text))
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error) if "sigma" in str(error) else f"not a number: {text}") from None


def parse_arguments(argv: list[str] | None) -> argparse.Namespace:
    # prog: as its own messages name it (argparse would take sys.argv[0], a runner's name in-process).
    parser = argparse.ArgumentParser(prog="evaluate_util", description=__doc__.split("\n\n")[0])
    parser.add_argument("--data-dir", type=path_argument, default=ROOT.parent / "shared" / "data" / "util")
    parser.add_argument("--output-dir", type=path_argument, default=ROOT / "out" / "util")
    parser.add_argument("--params", type=path_argument, default=ROOT / "config" / "eskf.yaml")
    parser.add_argument("--environment", type=path_argument,
                        default=ROOT / "config" / "environments" / "util_arena.yaml")
    parser.add_argument("--sigma-m", type=_sigma, default=None,
                        help="LOS TDOA noise std of the bound (m); default: the estimator's tdoa_std_m")
    parser.add_argument("--flights", nargs="+", default=FLIGHTS, choices=FLIGHTS, metavar="FLIGHT",
                        help=f"a subset of {', '.join(FLIGHTS)}")
    return parser.parse_args(argv)


def measured_pairs(flight: Flight, anchors: AnchorConstellation) -> list[tuple[int, int]]:
    """The anchor pairs the flight measured regularly: heard at least MIN_PAIR_SHARE as often as
    its most frequent pair (TDoA2 yields its ring plus a trickle of others when a slot is missed)."""
    counts = Counter(tuple(sorted(map(int, row))) for row in flight.tdoa[:, 1:3])
    regular = max(counts.values()) * MIN_PAIR_SHARE
    return sorted(pair for pair, count in counts.items()
                  if count >= regular and pair[0] in anchors and pair[1] in anchors)


def bound_along_truth(flight: Flight, anchors: AnchorConstellation, environment, pairs, sigma_m: float) -> dict:
    """The bound at the true positions of the motion span, every BOUND_SAMPLE_PERIOD_S."""
    truth = flight.truth
    span = None if truth is None else motion_span_s(truth[:, 0], truth[:, 3])
    if span is None:
        raise BagError("the truth never leaves the ground (or is missing): there is no motion span to bound")
    start_s, end_s = span
    times_s = np.arange(start_s, end_s, BOUND_SAMPLE_PERIOD_S)
    points_m = truth_at(times_s, truth)
    rows = pair_indices(pairs, anchors.ids)
    return summarise(evaluate_bound(environment, points_m, anchors.positions_m, rows, sigma_m))


def evaluate_flight(bag: pathlib.Path, output_dir: pathlib.Path, anchors, config, environment, sigma_m) -> dict:
    shutil.rmtree(output_dir, ignore_errors=True)
    output_dir.mkdir(parents=True)
    report, trajectory, flight = replay([bag], anchors, config, UTIL_LAYOUT, output_dir / "estimate",
                                        OUTPUT_RATE_HZ, "base_link")
    (output_dir / "report.json").write_text(json.dumps(report, indent=2) + "\n")
    plot_replay(output_dir / "trajectory.png", trajectory.time_s, trajectory.state[:, :3],
                trajectory.covariance[:, :3, :3], flight.truth, anchors)
    pairs = measured_pairs(flight, anchors)
    bound = bound_along_truth(flight, anchors, environment, pairs, sigma_m)
    rmse_motion_m, bound_rms_m = report["rmse_motion_m"], bound["rms_rmse_m"]
    return {
        "bag": str(bag),
        "pairs_measured": len(pairs),
        "rmse_motion_m": rmse_motion_m,
        "p95_error_m": report["p95_error_m"],
        "rmse_m": report["rmse_m"],
        "share_inside_95": report["position_nees"]["fraction_within_95"],
        "diverged": report["diverged"],
        "n_tdoa_rejected": report["n_tdoa_rejected"],
        "n_tdoa": report["n_tdoa"],
        "recovery_events": len(report["recovery_events"]),
        "realtime_factor": report["realtime_factor"],
        "bound_sigma_m": sigma_m,
        "bound_mean_rmse_m": bound["mean_rmse_m"],
        "bound_rms_m": bound_rms_m,
        # RMSE over RMS bound on the same truth points: how far the filter is from the bound.
        "rmse_to_bound_ratio": (None if rmse_motion_m is None or not bound_rms_m
                                else rmse_motion_m / bound_rms_m),
        "bound": bound,
    }


TABLE_HEADER = ("flight       pairs  RMSE motion  RMSE whole  p95 motion  in 95%    bound  bound RMS  RMSE/bound"
                "  rejected TDOA  recoveries  real time")


def table_row(name: str, result: dict) -> str:
    def metres(key: str, width: int) -> str:
        value = result[key]
        return f"{'-':>{width}}  " if value is None else f"{value:>{width}.3f} m"

    rejected = f"{result['n_tdoa_rejected']}/{result['n_tdoa']}"
    share = "-" if result["share_inside_95"] is None else f"{result['share_inside_95']:.0%}"
    ratio = "-" if result["rmse_to_bound_ratio"] is None else f"{result['rmse_to_bound_ratio']:.2f}"
    return (f"{name:<12} {result['pairs_measured']:>5} {metres('rmse_motion_m', 10)} {metres('rmse_m', 9)}"
            f" {metres('p95_error_m', 9)} {share:>6} {metres('bound_mean_rmse_m', 6)}"
            f" {metres('bound_rms_m', 8)} {ratio:>11}"
            f" {rejected:>14} {result['recovery_events']:>11} {result['realtime_factor']:>9.0f}x")


def main(argv: list[str] | None = None) -> int:
    arguments = parse_arguments(argv)
    summary_path = arguments.output_dir / "summary.json"
    try:
        check_writable(summary_path, "summary")
        anchors = load_anchors(arguments.data_dir / "anchors_0426.yaml")
        config = load_config(arguments.params)
        environment = load_environment(arguments.environment)
    except ConfigurationError as error:
        print(f"evaluate_util: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    # The bound for the noise the filter assumes, so the ratio measures the filter, not a σ mismatch.
    sigma_m = config.tdoa_std_m if arguments.sigma_m is None else arguments.sigma_m
    results = {}
    print(TABLE_HEADER)
    for name in arguments.flights:
        try:
            result = evaluate_flight(arguments.data_dir / f"{name}.bag", arguments.output_dir / name, anchors,
                                     config, environment, sigma_m)
        except (BagError, ConfigurationError) as error:  # one damaged or missing flight: the others still run
            results[name] = {"error": str(error)}
            print(f"{name:<12} failed: {error}")
            continue
        results[name] = result
        print(table_row(name, result))
    ratios = [result["rmse_to_bound_ratio"] for result in results.values()
              if result.get("rmse_to_bound_ratio") is not None]
    mean_ratio = float(np.mean(ratios)) if ratios else None
    if mean_ratio is not None:
        print(f"RMSE/bound over {len(ratios)} flight(s): {mean_ratio:.2f} on average")
    # Beside the flights' entries (the summary stays indexed by flight name).
    write_text_atomically(summary_path, json.dumps({**results, "mean_rmse_to_bound_ratio": mean_ratio}, indent=2)
                          + "\n")
    print(f"reports, estimate bags and plots under {arguments.output_dir}; summary {summary_path}")
    failed = [name for name, result in results.items() if "error" in result]
    if failed:
        print(f"evaluate_util: {len(failed)} of {len(results)} flights failed: {', '.join(failed)}", file=sys.stderr)
        return EXIT_FLIGHT_FAILED
    return 0


if __name__ == "__main__":
    sys.exit(main())
