"""The project's main job: the system evaluation, from sensor placement to the live graph, in four parts.

[1/4] every UTIL flight through the live graph (`play` → `eskf_node` → `record`, real DDS on
loopback; `uwb_evaluation.live_flight`), CONCURRENCY flights at a time, judged against truth
and the LOS bound of the pairs it measured, and set against the offline replay of the same
flight (the largest position difference at the same stamps); [2/4] design → deploy →
evaluate: `placement optimize` lays out the cafeteria/hallway for the target on all five of
its routes (every route's mean bound within the target), then a handheld walks the
environment's route through the emulated deployment (`handheld_emulator` → `lps_driver_node`
→ `eskf_node`; `uwb_evaluation.emulated_deployment`), judged point by point against the
design's bound; [3/4] five emulated agents at once on the environment's five
routes, one driver and one ESKF per namespace; [4/4] the report of every judged run
(`uwb_evaluation.core.report`) in OUTPUT_DIR/report/ (index.html, figures, report.json).

Prints where it is, a line per run; writes OUTPUT_DIR/summary.json. A part or run that fails
is reported and the others still run (exit 1); a user's mistake exits 2 with one line.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from uwb_bag.reader import UTIL_LAYOUT, BagError
from uwb_common.core.anchors import load_anchors
from uwb_common.core.arguments import path_argument, positive_integer, positive_number
from uwb_common.core.command import run_command
from uwb_common.core.errors import ConfigurationError
from uwb_common.core.exit_codes import EXIT_FAILED
from uwb_common.core.output_files import check_writable, write_text_atomically
from uwb_common.core.ros_environment import enforce_loopback_environment
from uwb_common.core.yaml_files import read_node_parameters
from uwb_common.processes import ProcessLauncher, executable_path
from uwb_eskf.core.config import PARAMS_FILE_NODE
from uwb_eskf.offline import load_config, replay
from uwb_evaluation.core.judgement import RunJudgement, Track, group_summary
from uwb_evaluation.core.report import Layout, check_report_directory, write_report
from uwb_evaluation.core.routes import route_names
from uwb_evaluation.emulated_deployment import (
    DeploymentError,
    DeploymentResult,
    Design,
    run_emulated_deployment,
)
from uwb_evaluation.live_flight import PLAYBACK_HISTORY_S, FlightOutcome, LiveRecording, run_live_flights
from uwb_placement.arguments import sigma_argument
from uwb_placement.core.environment import load_environment
from uwb_placement.core.pairs import pairs_for

PROG = "evaluate_system"
ROOT = pathlib.Path(__file__).resolve().parents[1]
FLIGHTS = ("0426-traj1", "0426-traj2", "0426-traj3", "0426-traj5", "0426-traj6", "0426-traj9", "0426-traj13",
           "0426-traj14")
PARTS = ("util", "deployment", "agents")
# Two flights side by side at real time: on 2 cores both nodes kept up on quieter days
# (measured: README) and the eight took about four and a half minutes; on 2026-12-21 one or two
# flights of each run fell behind (played at a half to a quarter of real time, none lost: the
# line says so) and the eight took 5-9 minutes.
CONCURRENCY, RATE = 2, 1.0
# A player that took longer than this × the flight's time (at --rate) was held back: the graph
# did not keep up with real time (the recording is still whole, as the replay's).
KEPT_UP_FACTOR = 1.1
SAME_STAMP_S = 1e-6
DESIGN_TARGET_M, DESIGN_MAX_ANCHORS, DESIGN_SEED = 0.20, 16, 0
# Where people walk, all of it: the environment's sample set that joins its five routes.
DESIGN_SAMPLES = "all_routes"
# One handheld at the ESKF's publish rate; five at a lower IMU rate, so that five drivers, five
# filters, five recorders and the emulator fit two cores (measured: 1.3 cores at 200 Hz, 2.4 at 420).
HANDHELD_IMU_RATE_HZ, AGENTS_IMU_RATE_HZ = 420.0, 200.0


def parse_arguments(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    parser.add_argument("--data-dir", type=path_argument, default=ROOT.parent / "shared" / "data" / "util")
    parser.add_argument("--output-dir", type=path_argument, default=ROOT / "out" / "system")
    parser.add_argument("--params", type=path_argument, default=ROOT / "config" / "eskf.yaml",
                        help="eskf_node's params file, for the UTIL flights and every emulated agent alike")
    parser.add_argument("--environment", type=path_argument,
                        default=ROOT / "config" / "environments" / "util_arena.yaml",
                        help="the UTIL flights' building model")
    parser.add_argument("--deployment-environment", type=path_argument,
                        default=ROOT / "config" / "environments" / "cafeteria_hallway.yaml",
                        help="the space designed and deployed in emulation (its trajectory sample sets are the routes)")
    parser.add_argument("--sigma-m", type=sigma_argument, default=None,
                        help="LOS TDOA noise std of the UTIL flights' bound (m); default: the estimator's tdoa_std_m")
    parser.add_argument("--flights", nargs="+", default=FLIGHTS, choices=FLIGHTS, metavar="FLIGHT",
                        help=f"a subset of {', '.join(FLIGHTS)}")
    parser.add_argument("--parts", nargs="+", default=PARTS, choices=PARTS,
                        help="which parts to run (the report is always written)")
    parser.add_argument("--rate", type=positive_number, default=RATE, help="bag seconds per wall second")
    parser.add_argument("--concurrency", type=positive_integer, default=CONCURRENCY,
                        help="flights through the graph at a time")
    return parser.parse_args(argv)


@dataclass
class PartResult:
    entries: dict  # run name → its figures, or {"error": why}
    judgements: list[RunJudgement] = field(default_factory=list)
    layouts: list[Layout] = field(default_factory=list)


class Job:
    """What the parts share: the arguments, the filter's configuration, and the design (made once)."""

    def __init__(self, arguments: argparse.Namespace) -> None:
        self.arguments = arguments
        self.config = load_config(arguments.params)
        self.util_environment = load_environment(arguments.environment)
        self.deployment_environment = load_environment(arguments.deployment_environment)
        self.util_anchors_file = arguments.data_dir / "anchors_0426.yaml"
        self.util_anchors = load_anchors(self.util_anchors_file)
        # The bound for the noise the filter assumes, so the ratio measures the filter, not a σ mismatch.
        self.sigma_m = self.config.tdoa_std_m if arguments.sigma_m is None else arguments.sigma_m

    @cached_property
    def design(self) -> tuple[Design, Layout, dict[str, float]]:
        """`placement optimize` of the deployment environment's routes for the target (about 1.5 min):
        the design, its layout for the report, and each route's mean bound (m)."""
        directory = self.arguments.output_dir / "design"
        directory.mkdir(parents=True, exist_ok=True)
        anchors_file, report_file = directory / "anchors.yaml", directory / "design.json"
        for stale in (anchors_file, report_file):  # placement never overwrites
            stale.unlink(missing_ok=True)
        result = subprocess.run(
            [str(executable_path("uwb_placement", "placement")), "optimize", "--environment",
             str(self.arguments.deployment_environment), "--target", str(DESIGN_TARGET_M), "--max-anchors",
             str(DESIGN_MAX_ANCHORS), "--seed", str(DESIGN_SEED), "--samples", DESIGN_SAMPLES,
             "--output", str(anchors_file), "--report", str(report_file)], capture_output=True, text=True)
        if result.returncode != 0:
            raise DeploymentError(f"placement optimize failed: {result.stderr.strip().splitlines()[-1]}")
        design = Design.load(anchors_file, report_file)
        report = json.loads(report_file.read_text())
        layout = Layout(f"{self.deployment_environment.name}: the design", self.deployment_environment,
                        design.anchors, design.pairs, design.sigma_m, DESIGN_TARGET_M, report["mean_rmse_m"],
                        height_m=1.2)
        return design, layout, {entry["name"]: entry["mean_rmse_m"] for entry in report["samples"]["sets"]}


def progress(part: int, title: str, text: str) -> None:
    print(f"[{part}/{len(PARTS) + 1}] {title}: {text}", flush=True)


def difference_to_replay_m(estimate: Track, bag: pathlib.Path, anchors, config, publish_rate_hz: float) -> float | None:
    """The largest distance between the live estimate and the offline replay's (at the node's
    output rate and playback history) at the same stamps; None when some live stamp has no replayed twin."""
    config = replace(config, history_length_s=PLAYBACK_HISTORY_S)
    _, trajectory, _ = replay([bag], anchors, config, UTIL_LAYOUT, None, publish_rate_hz, "base_link")
    index = np.clip(np.searchsorted(trajectory.time_s, estimate.time_s), 0, len(trajectory.time_s) - 1)
    if not np.all(np.abs(trajectory.time_s[index] - estimate.time_s) < SAME_STAMP_S):
        return None
    return float(np.linalg.norm(trajectory.state[index, :3] - estimate.position_m, axis=1).max())


def played_line(recording: LiveRecording, rate: float) -> str:
    """How long the flight took, and whether the graph kept up with real time while it played."""
    line = f"played and recorded in {recording.wall_time_s:.0f} s"
    played, truth_s = recording.played, recording.truth.time_s
    flight_s = truth_s[-1] - truth_s[0] if truth_s.size else 0.0
    if played.elapsed_s > KEPT_UP_FACTOR * flight_s / rate:
        line += (f"; the graph fell behind real time: {flight_s:.0f} s of flight took {played.elapsed_s:.0f} s to "
                 f"play, the player held back {played.held_back} times by a slow subscriber")
    return line


def flight_entry(outcome: FlightOutcome, replay_difference_m: float) -> dict:
    return {**outcome.judgement.summary(), "wall_time_s": outcome.recording.wall_time_s,
            "play_elapsed_s": outcome.recording.played.elapsed_s, "play_held_back": outcome.recording.played.held_back,
            "node_counters": outcome.recording.node_counters, "innovations_recorded": outcome.recording.n_innovations,
            "max_difference_to_replay_m": replay_difference_m}


def run_line(entry: dict) -> str:
    """A judged run's figures in one line."""
    ratio = entry["rmse_to_bound_ratio"]
    rejected = "" if entry["n_tdoa_rejected"] is None else f"  rejected {entry['n_tdoa_rejected']}/{entry['n_tdoa']}"
    return (f"RMSE {entry['rmse_m']:.3f} m  p95 {entry['p95_error_m']:.3f} m  bound RMS {entry['bound_rms_m']:.3f} m"
            f"  RMSE/bound {'-' if ratio is None else f'{ratio:.2f}'}{rejected}"
            f"  recoveries {len(entry['recoveries'])}")


def _millimetres(value_m: float | None) -> str:
    return "stamps differ" if value_m is None else f"{1e3 * value_m:.3f} mm"


def util_flights_live(job: Job, part: int, title: str) -> PartResult:
    """Part 1: every UTIL flight through the live graph."""
    arguments = job.arguments
    bags = {name: arguments.data_dir / f"{name}.bag" for name in arguments.flights}
    publish_rate_hz = read_node_parameters(arguments.params, PARAMS_FILE_NODE)["publish_rate_hz"]
    progress(part, title, f"{len(bags)} flight(s), {arguments.concurrency} at a time at {arguments.rate:g}× real time")

    def on_done(outcome: FlightOutcome) -> None:
        if outcome.error is not None:
            progress(part, title, f"{outcome.name:<12} failed: {outcome.error}")
        else:
            progress(part, title, f"{outcome.name:<12} {played_line(outcome.recording, arguments.rate)}")

    outcomes = run_live_flights(bags, job.util_anchors_file, arguments.params, job.util_environment, job.sigma_m,
                                arguments.output_dir / "util_live", arguments.rate, arguments.concurrency, on_done)
    progress(part, title, "each recording judged, and set against the offline replay of its flight")
    result = PartResult({})
    for outcome in outcomes:
        if outcome.error is not None:
            result.entries[outcome.name] = {"error": outcome.error}
            continue
        difference_m = difference_to_replay_m(outcome.judgement.estimate, bags[outcome.name], job.util_anchors,
                                              job.config, publish_rate_hz)
        result.entries[outcome.name] = entry = flight_entry(outcome, difference_m)
        result.judgements.append(outcome.judgement)
        progress(part, title, f"{outcome.name:<12} {run_line(entry)}  live−replay {_millimetres(difference_m)}")
    if result.judgements:
        ring = pairs_for("ring", job.util_anchors.ids)
        result.layouts.append(Layout("UTIL arena, TDoA2 ring", job.util_environment, job.util_anchors, ring,
                                     job.sigma_m))
        _print_group(part, title, result)
    return result


def emulated_handheld(job: Job, part: int, title: str) -> PartResult:
    """Part 2: the design, then one handheld walking the environment's own route through it."""
    progress(part, title, f"placement optimize for every route (target {DESIGN_TARGET_M:.2f} m)")
    design, layout, route_bounds_m = job.design
    routes = ", ".join(f"{name} {bound_m:.3f} m" for name, bound_m in route_bounds_m.items())
    progress(part, title, f"{len(design.anchors.ids)} anchors in {len(design.pairs)} pairs, mean bound "
                          f"{layout.mean_bound_m:.3f} m over the routes ({routes})")
    route = job.deployment_environment.default_samples
    progress(part, title, f"a handheld walks '{route}' (TDoA3, NLOS of the environment, IMU at "
                          f"{HANDHELD_IMU_RATE_HZ:g} Hz), in real time")
    deployment = _deploy(job, [route], HANDHELD_IMU_RATE_HZ, "handheld")
    result = _deployment_result(part, title, deployment)
    result.layouts.append(layout)
    return result


def five_agents(job: Job, part: int, title: str) -> PartResult:
    """Part 3: five handhelds at once, one per route of the environment, in the same design."""
    routes = route_names(job.deployment_environment)
    progress(part, title, f"{len(routes)} handhelds at once ({', '.join(routes)}; IMU at {AGENTS_IMU_RATE_HZ:g} Hz)")
    deployment = _deploy(job, routes, AGENTS_IMU_RATE_HZ, "agents")
    # Their own group: judged together, drawn together.
    for agent in deployment.agents:
        agent.judgement.group = f"{len(routes)} emulated agents at once"
    result = _deployment_result(part, title, deployment)
    _print_group(part, title, result)
    return result


def _deploy(job: Job, routes: list[str], imu_rate_hz: float, name: str) -> DeploymentResult:
    design, _, _ = job.design
    work_dir = job.arguments.output_dir / name
    work_dir.mkdir(parents=True, exist_ok=True)
    launcher = ProcessLauncher(work_dir)
    try:
        return run_emulated_deployment(job.arguments.deployment_environment, design, routes, work_dir, launcher,
                                       eskf_params=job.arguments.params,
                                       driver_params=ROOT / "config" / "lps_driver.yaml", imu_rate_hz=imu_rate_hz)
    finally:
        launcher.stop_all()


def _deployment_result(part: int, title: str, deployment: DeploymentResult) -> PartResult:
    """Each agent's line: its figures and whether the machine kept up with it; one that fell
    behind real time says so first (its RMSE is then the loaded machine's, not the estimator's),
    one without an estimate is a failed line with its reason. The other agents and parts go on."""
    result = PartResult({})
    for agent in deployment.agents:
        name = agent.judgement.name
        entry = {**agent.judgement.summary(), "cpu_cores": agent.cpu_cores,
                 "behind_real_time": agent.behind_real_time,
                 "output_lag_s": None if agent.output_lag is None else dataclasses.asdict(agent.output_lag)}
        result.entries[name] = entry
        if entry["rmse_m"] is None:
            entry["error"] = (f"no estimate in the scored span ({entry['n_estimates_scored']} estimates scored); "
                              f"{agent.machine_line()}")
            progress(part, title, f"{name} failed: {entry['error']}")
            continue
        result.judgements.append(agent.judgement)
        if agent.behind_real_time:
            progress(part, title, f"{name}: the machine {agent.machine_line()}; measured on it: {run_line(entry)}")
        else:
            progress(part, title, f"{name}: {run_line(entry)}; the machine {agent.machine_line()}")
    cpu = ", ".join(f"{name} {share:.2f}" for name, share in deployment.cpu_share.items())
    progress(part, title, f"CPU (cores, all agents): {cpu}; {deployment.wall_time_s:.0f} s")
    result.entries["cpu_cores"] = deployment.cpu_share
    return result


def _print_group(part: int, title: str, result: PartResult) -> None:
    for group, figures in group_summary(result.judgements).items():
        spread = f" ± {figures['std_rmse_m']:.3f} m" if len(figures["runs"]) > 1 else ""
        progress(part, title, f"{group}: RMSE {figures['mean_rmse_m']:.3f} m{spread} over {len(figures['runs'])} "
                              f"run(s), RMSE/bound {figures['mean_rmse_to_bound_ratio']:.2f} on average")


SECTIONS: tuple[tuple[str, str, Callable[[Job, int, str], PartResult]], ...] = (
    ("util", "UTIL flights through the live graph", util_flights_live),
    ("deployment", "design → deploy → evaluate (emulated handheld)", emulated_handheld),
    ("agents", "five emulated agents at once", five_agents),
)


def _failure_reasons(summary: dict) -> list[str]:
    """Every failed part or line of the summary with its reason."""
    reasons = []
    for title, entries in summary.items():
        if "error" in entries:
            reasons.append(f"{title}: {entries['error']}")
            continue
        reasons += [f"{title}: {name}: {entry['error']}" for name, entry in entries.items()
                    if isinstance(entry, dict) and "error" in entry]
    return reasons


def main(argv: list[str] | None = None) -> int:
    arguments = parse_arguments(argv)
    summary_path = arguments.output_dir / "summary.json"
    return run_command(PROG, lambda: evaluate(arguments, summary_path), output=summary_path,
                       interrupted=f"{summary_path} not written")


def evaluate(arguments: argparse.Namespace, summary_path: pathlib.Path) -> int:
    """Every part asked for, the report and the summary; a part that fails is reported and the others still run."""
    check_writable(summary_path, "summary")
    check_report_directory(arguments.output_dir / "report")
    job = Job(arguments)
    enforce_loopback_environment()  # and a ROS domain of its own, inherited by every node it starts
    started_s = time.monotonic()
    summary, judgements, layouts, failed = {}, [], [], []
    for part, (key, title, section) in enumerate(SECTIONS, start=1):
        if key not in arguments.parts:
            continue
        try:
            result = section(job, part, title)
        except (BagError, ConfigurationError, DeploymentError, OSError) as error:
            summary[title] = {"error": str(error)}
            progress(part, title, f"failed: {error}")
            failed.append(title)
            continue
        summary[title] = result.entries
        judgements += result.judgements
        layouts += result.layouts
        failed += [f"{title}: {name}" for name, entry in result.entries.items() if "error" in entry]
    report_part = len(SECTIONS) + 1
    try:  # with what it lacks, and why
        index = write_report(arguments.output_dir / "report", judgements, layouts,
                             title="UWB TDOA localisation: system evaluation",
                             notes={"σ of the UTIL flights' bound": f"{job.sigma_m:g} m (the filter's tdoa_std_m)"},
                             failures=_failure_reasons(summary))
        progress(report_part, "report", str(index))
    except (ValueError, ConfigurationError) as error:
        progress(report_part, "report", f"failed: {error}")
        failed.append("report")
    summary["wall_time_s"] = time.monotonic() - started_s
    write_text_atomically(summary_path, json.dumps(summary, indent=2, default=float) + "\n")
    print(f"summary {summary_path} ({summary['wall_time_s']:.0f} s)")
    if failed:
        print(f"{PROG}: {len(failed)} part(s) failed: {', '.join(failed)}", file=sys.stderr)
        return EXIT_FAILED
    return 0


if __name__ == "__main__":
    sys.exit(main())
