"""The project's main job: the system evaluation, in parts, each judged against the placement bound.

[1/4] every UTIL flight through the live graph (`play` → `eskf_node` → `record`, real DDS on
loopback; `uwb_evaluation.live_flight`), CONCURRENCY flights at a time, each then set against
the offline replay of the same flight (the largest position difference at the same stamps:
the live graph lost or reordered nothing when it is 0); [2/4] the emulated cafeteria
deployment and [3/4] five emulated agents plug in at SECTIONS (not yet wired here); [4/4] the
report (`uwb_evaluation.core.report`) of every judged run, into OUTPUT_DIR/report/.

Prints a line per flight as it ends and writes OUTPUT_DIR/summary.json. A part or flight that
fails is reported and the others still run (exit 1); a user's mistake exits 2 with one line.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import signal
import sys
import time

import numpy as np

from uwb_common.core.anchors import load_anchors
from uwb_common.core.arguments import path_argument
from uwb_common.core.errors import ConfigurationError
from uwb_common.core.output_files import check_writable, write_text_atomically
from uwb_common.core.yaml_files import read_node_parameters
from uwb_eskf.bag_io import UTIL_LAYOUT, BagError
from uwb_eskf.core.config import PARAMS_FILE_NODE
from uwb_eskf.replay import load_config, replay
from uwb_evaluation.core.judgement import Track
from uwb_evaluation.core.report import write_report
from uwb_evaluation.live_flight import FlightOutcome, run_live_flights
from uwb_placement.core.bound import check_sigma
from uwb_placement.core.environment import load_environment

PROG = "evaluate_system"
ROOT = pathlib.Path(__file__).resolve().parents[1]
FLIGHTS = ("0426-traj1", "0426-traj2", "0426-traj3", "0426-traj5", "0426-traj6", "0426-traj9", "0426-traj13",
           "0426-traj14")
PARTS = 4
# Two flights side by side at real time: on 2 cores both nodes keep up (measured: README), and
# the eight take about four and a half minutes.
CONCURRENCY, RATE = 2, 1.0
SAME_STAMP_S = 1e-6
EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 1, 2, 130


def _sigma(text: str) -> float:
    try:
        return check_sigma(float(text))
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error) if "sigma" in str(error) else f"not a number: {text}") from None


def _positive(kind):
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text}") from None
        if not value > 0 or not np.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
        return value

    return parse


def parse_arguments(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    parser.add_argument("--data-dir", type=path_argument, default=ROOT.parent / "shared" / "data" / "util")
    parser.add_argument("--output-dir", type=path_argument, default=ROOT / "out" / "system")
    parser.add_argument("--params", type=path_argument, default=ROOT / "config" / "eskf.yaml")
    parser.add_argument("--environment", type=path_argument,
                        default=ROOT / "config" / "environments" / "util_arena.yaml")
    parser.add_argument("--sigma-m", type=_sigma, default=None,
                        help="LOS TDOA noise std of the bound (m); default: the estimator's tdoa_std_m")
    parser.add_argument("--flights", nargs="+", default=FLIGHTS, choices=FLIGHTS, metavar="FLIGHT",
                        help=f"a subset of {', '.join(FLIGHTS)}")
    parser.add_argument("--rate", type=_positive(float), default=RATE, help="bag seconds per wall second")
    parser.add_argument("--concurrency", type=_positive(int), default=CONCURRENCY,
                        help="flights through the graph at a time")
    return parser.parse_args(argv)


def progress(part: int, title: str, text: str) -> None:
    print(f"[{part}/{PARTS}] {title}: {text}", flush=True)


def difference_to_replay_m(estimate: Track, bag: pathlib.Path, anchors, config, publish_rate_hz: float) -> float | None:
    """The largest distance between the live estimate and the offline replay's (at the node's
    output rate) at the same stamps; None when some live stamp has no replayed twin."""
    _, trajectory, _ = replay([bag], anchors, config, UTIL_LAYOUT, None, publish_rate_hz, "base_link")
    index = np.clip(np.searchsorted(trajectory.time_s, estimate.time_s), 0, len(trajectory.time_s) - 1)
    if not np.all(np.abs(trajectory.time_s[index] - estimate.time_s) < SAME_STAMP_S):
        return None
    return float(np.linalg.norm(trajectory.state[index, :3] - estimate.position_m, axis=1).max())


def flight_entry(outcome: FlightOutcome, replay_difference_m: float) -> dict:
    return {**outcome.judgement.summary(), "wall_time_s": outcome.recording.wall_time_s,
            "node_counters": outcome.recording.node_counters, "innovations_recorded": outcome.recording.n_innovations,
            "max_difference_to_replay_m": replay_difference_m}


def flight_line(name: str, entry: dict) -> str:
    ratio = entry["rmse_to_bound_ratio"]
    return (f"{name:<12} RMSE {entry['rmse_m']:.3f} m  p95 {entry['p95_error_m']:.3f} m  bound RMS "
            f"{entry['bound_rms_m']:.3f} m  RMSE/bound {'-' if ratio is None else f'{ratio:.2f}'}  rejected "
            f"{entry['n_tdoa_rejected']}/{entry['node_counters']['tdoa']}  recoveries {len(entry['recoveries'])}  "
            f"live−replay {_millimetres(entry['max_difference_to_replay_m'])}  ({entry['wall_time_s']:.0f} s)")


def _millimetres(value_m: float | None) -> str:
    return "stamps differ" if value_m is None else f"{1e3 * value_m:.3f} mm"


def util_flights_live(arguments: argparse.Namespace, config, environment, sigma_m: float) -> tuple[dict, list]:
    """Part 1: {flight: summary or {"error"}} and the judgements."""
    title = "UTIL flights through the live graph"
    anchors_file = arguments.data_dir / "anchors_0426.yaml"
    anchors = load_anchors(anchors_file)
    bags = {name: arguments.data_dir / f"{name}.bag" for name in arguments.flights}
    publish_rate_hz = read_node_parameters(arguments.params, PARAMS_FILE_NODE)["publish_rate_hz"]
    progress(1, title, f"{len(bags)} flight(s), {arguments.concurrency} at a time at {arguments.rate:g}× real time")

    def on_done(outcome: FlightOutcome) -> None:
        if outcome.error is not None:
            progress(1, title, f"{outcome.name:<12} failed: {outcome.error}")
        else:
            summary = outcome.judgement.summary()
            progress(1, title, f"{outcome.name:<12} live: RMSE {summary['rmse_m']:.3f} m, "
                               f"{outcome.recording.wall_time_s:.0f} s")

    outcomes = run_live_flights(bags, anchors_file, arguments.params, environment, sigma_m,
                                arguments.output_dir / "util_live", arguments.rate, arguments.concurrency, on_done)
    results, judgements = {}, []
    for outcome in outcomes:
        if outcome.error is not None:
            results[outcome.name] = {"error": outcome.error}
            continue
        difference_m = difference_to_replay_m(outcome.judgement.estimate, bags[outcome.name], anchors, config,
                                              publish_rate_hz)
        results[outcome.name] = entry = flight_entry(outcome, difference_m)
        judgements.append(outcome.judgement)
        progress(1, title, flight_line(outcome.name, entry))
    ratios = [entry["rmse_to_bound_ratio"] for entry in results.values() if entry.get("rmse_to_bound_ratio")]
    if ratios:
        progress(1, title, f"RMSE/bound over {len(ratios)} flight(s): {np.mean(ratios):.2f} on average")
    return results, judgements


# Parts 2 and 3 (the emulated cafeteria deployment, five emulated agents) are added here as
# (title, function(arguments, config, environment, sigma_m) -> (results, judgements)) once
# uwb_evaluation.emulated_deployment has a design to deploy.
SECTIONS = ((1, "UTIL flights through the live graph", util_flights_live),)


def main(argv: list[str] | None = None) -> int:
    arguments = parse_arguments(argv)
    summary_path = arguments.output_dir / "summary.json"
    try:
        check_writable(summary_path, "summary")
        config = load_config(arguments.params)
        environment = load_environment(arguments.environment)
        load_anchors(arguments.data_dir / "anchors_0426.yaml")
    except ConfigurationError as error:
        print(f"{PROG}: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    # The bound for the noise the filter assumes, so the ratio measures the filter, not a σ mismatch.
    sigma_m = config.tdoa_std_m if arguments.sigma_m is None else arguments.sigma_m
    # SIGTERM as Ctrl-C: every part stops the processes it started.
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    started_s = time.monotonic()
    summary, judgements, failed = {}, [], []
    try:
        for part, title, section in SECTIONS:
            try:
                summary[title], judged = section(arguments, config, environment, sigma_m)
            except (BagError, ConfigurationError, OSError) as error:
                summary[title] = {"error": str(error)}
                progress(part, title, f"failed: {error}")
                failed.append(title)
                continue
            judgements += judged
            failed += [f"{title}: {name}" for name, entry in summary[title].items() if "error" in entry]
        report_dir = arguments.output_dir / "report"
        try:
            index = write_report(report_dir, judgements, title="UWB TDOA localisation: system evaluation",
                                 notes={"σ of the bound": f"{sigma_m:g} m (the filter's tdoa_std_m)"})
            progress(4, "report", str(index))
        except (ValueError, ConfigurationError) as error:
            progress(4, "report", f"failed: {error}")
            failed.append("report")
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted; {summary_path} not written", file=sys.stderr)
        return EXIT_INTERRUPTED
    summary["wall_time_s"] = time.monotonic() - started_s
    write_text_atomically(summary_path, json.dumps(summary, indent=2, default=float) + "\n")
    print(f"summary {summary_path} ({summary['wall_time_s']:.0f} s)")
    if failed:
        print(f"{PROG}: {len(failed)} part(s) failed: {', '.join(failed)}", file=sys.stderr)
        return EXIT_FAILED
    return 0


if __name__ == "__main__":
    sys.exit(main())
