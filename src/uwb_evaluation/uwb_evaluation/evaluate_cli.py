"""`uwb-evaluate`: recorded runs (bags with TDOA, IMU and truth) and their anchors → the evaluation report.

    uwb-evaluate BAG [BAG ...] --anchors ANCHORS.yaml [--params PARAMS.yaml] [--profile util | topic options]
                 [--environment ENV.yaml] [--sigma-m S] [--span motion|whole] [--set NAME=VALUE ...]
                 [--jobs N | --dask ADDRESS] --output-dir DIR

Each bag (ROS 1 or ROS 2) is one run: replayed offline through the ESKF as `replay` does, its
estimate judged against its truth over the motion span (--span whole: all of it), and the true
path against the placement bound for the anchor pairs the run measured, in --environment
(default: free space around the anchors, the LOS bound), with σ the estimator's tdoa_std_m
unless --sigma-m. `--set` overrides parameters of --params (one setting of a sweep: its runs
form one group of the report).

Bags run in parallel on a local process pool (--jobs), or on an existing Dask cluster with --dask
(`pip install distributed`; its workers need this workspace installed and must see the bags at
the same paths). One line per bag as it finishes; a bag that fails is reported and the others
still run (exit 1).
"""

from __future__ import annotations

import argparse
import concurrent.futures
import contextlib
import multiprocessing
import multiprocessing.forkserver
import os
import pathlib
import signal
import sys
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np
import yaml

from uwb_bag.reader import BagError, TopicLayout
from uwb_common.core.anchors import AnchorConstellation, load_anchors
from uwb_common.core.arguments import path_argument, positive_integer
from uwb_common.core.command import run_command
from uwb_common.core.errors import ConfigurationError
from uwb_common.core.exit_codes import EXIT_FAILED
from uwb_common.core.output_files import check_writable
from uwb_common.core.yaml_files import read_node_parameters
from uwb_common.ros.paths import resolve_path
from uwb_eskf.core.config import PARAMS_FILE_NODE, EskfConfig
from uwb_eskf.core.metrics import motion_span_s
from uwb_eskf.node_settings import DEFAULT_PUBLISH_RATE_HZ, SHELL_PARAMETER_NAMES
from uwb_eskf.offline import add_recording_arguments, load_config, recording_layout, replay
from uwb_evaluation.core.free_space import free_space_around
from uwb_evaluation.core.judgement import BoundSetup, RunJudgement, Track, judge_run, measured_pairs
from uwb_evaluation.core.report import REPORT_JSON, check_report_directory, write_report
from uwb_placement.arguments import sigma_argument
from uwb_placement.core.environment import Environment, load_environment

PROG = "uwb-evaluate"
DASK_CONNECT_TIMEOUT_S = 3


@dataclass(frozen=True)
class EvaluationSetup:
    """What every run is evaluated with; sent to each worker (pickled)."""

    anchors: AnchorConstellation
    config: EskfConfig
    layout: TopicLayout
    environment: Environment
    sigma_m: float
    bound_label: str
    group: str
    output_rate_hz: float  # the estimate sampled as eskf_node publishes it (publish_rate_hz of the params)
    span: str = "motion"  # the part of each run scored: "motion" (airborne) or "whole" (all the truth)


def evaluate_bag(bag: pathlib.Path, setup: EvaluationSetup) -> RunJudgement:
    """One run replayed and judged. A top-level function of picklable arguments and result, so that a
    pool or Dask worker can run it."""
    report, trajectory, flight = replay([bag], setup.anchors, setup.config, setup.layout, None, setup.output_rate_hz,
                                        "base_link")
    if "no_estimate_reason" in report:
        raise BagError(f"no estimate: {report['no_estimate_reason']}")
    if flight.truth is None:
        raise BagError(f"holds no truth on {setup.layout.truth_topic or 'any topic (give --truth-topic)'}")
    span_s = scored_span_s(flight.truth, setup.span)
    if span_s is None:
        raise BagError("the truth never rises above the ground: there is no motion span to score "
                       "(--span whole scores a ground robot's run)")
    bound = BoundSetup(setup.environment, setup.anchors, measured_pairs(flight.tdoa, setup.anchors), setup.sigma_m,
                       setup.bound_label)
    return judge_run(run_name(bag), setup.group, Track(trajectory.time_s, trajectory.state[:, :3]),
                     Track.from_rows(flight.truth), span_s, bound, flight.tdoa,
                     n_tdoa_rejected=report["n_tdoa_rejected"], recoveries=report["recovery_events"])


def scored_span_s(truth: np.ndarray, span: str) -> tuple[float, float] | None:
    """The motion span (from 2 s after the truth first rises above 0.3 m to 1 s before it last
    falls below: a flight without its take-off and landing), or all of the truth."""
    if span == "whole":
        return float(truth[0, 0]), float(truth[-1, 0])
    return motion_span_s(truth[:, 0], truth[:, 3])


def run_name(bag: pathlib.Path) -> str:
    """A ROS 1 bag's or MCAP file's stem, a ROS 2 bag directory's name."""
    return bag.stem if bag.is_file() else bag.name



def _override(text: str) -> tuple[str, object]:
    name, equals, value = text.partition("=")
    if not (equals and name.strip()):
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    try:
        return name.strip(), yaml.safe_load(value)  # as a params file would give it: 0.1, true, [0, 1]
    except yaml.YAMLError:
        raise argparse.ArgumentTypeError(f"{name}: cannot read the value {value!r}") from None


def parse_arguments(argv: Sequence[str] | None) -> tuple[argparse.Namespace, TopicLayout]:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    parser.add_argument("bags", nargs="+", type=path_argument, metavar="BAG", help="one run per bag")
    add_recording_arguments(parser)
    parser.add_argument("--environment", type=path_argument,
                        help="building model for the bound (default: free space around the anchors)")
    parser.add_argument("--sigma-m", type=sigma_argument,
                        help="LOS TDOA noise std of the bound (m); default: tdoa_std_m")
    parser.add_argument("--span", choices=("motion", "whole"), default="motion",
                        help="scored part of each run: motion (airborne, without take-off and landing; default) "
                             "or whole (all of the truth, e.g. a ground robot)")
    parser.add_argument("--set", type=_override, action="append", default=[], metavar="NAME=VALUE",
                        dest="overrides", help="override an ESKF parameter of --params (repeatable)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--jobs", type=positive_integer, default=os.cpu_count() or 1,
                       help="bags evaluated at once on this machine (default: the CPU count)")
    where.add_argument("--dask", metavar="ADDRESS", help="evaluate on this Dask scheduler (e.g. tcp://host:8786)")
    parser.add_argument("--output-dir", required=True, type=path_argument, help="where the report is written")
    arguments = parser.parse_args(argv)
    return arguments, recording_layout(parser, arguments)


def load_setup(arguments: argparse.Namespace, layout: TopicLayout) -> EvaluationSetup:
    anchors = load_anchors(arguments.anchors)
    params = resolve_path(arguments.params)
    config = load_config(params)
    group = params.name
    if arguments.overrides:
        overrides = dict(arguments.overrides)
        config = EskfConfig.from_parameters({**config.to_parameters(), **overrides}, "--set",
                                            other_names=SHELL_PARAMETER_NAMES)
        group += " " + " ".join(f"{name}={value}" for name, value in overrides.items())
    if arguments.environment is None:
        environment, label = free_space_around(anchors), "LOS bound of the measured pairs"
    else:
        environment = load_environment(arguments.environment)
        label = f"bound in {environment.name} of the measured pairs"
    # By default the bound for the noise the filter assumes, so the ratio measures the filter, not a σ mismatch.
    sigma_m = config.tdoa_std_m if arguments.sigma_m is None else arguments.sigma_m
    output_rate_hz = read_node_parameters(params, PARAMS_FILE_NODE).get("publish_rate_hz", DEFAULT_PUBLISH_RATE_HZ)
    return EvaluationSetup(anchors, config, layout, environment, sigma_m, label, group, float(output_rate_hz),
                           arguments.span)


def check_bags(bags: Sequence[pathlib.Path]) -> None:
    """Every bag exists and names a run of its own (the report goes by run name)."""
    missing = [str(bag) for bag in bags if not bag.exists()]
    if missing:
        raise ConfigurationError(f"bag not found: {', '.join(missing)}")
    by_name: dict[str, pathlib.Path] = {}
    for bag in bags:
        if (other := by_name.setdefault(run_name(bag), bag)) != bag:
            raise ConfigurationError(f"{other} and {bag} are both run '{run_name(bag)}': give each run once, "
                                     "under a name of its own")


# What evaluating on a pool or a cluster comes to: submit(function, *arguments) → a future, and
# as_completed(futures) yielding each future as it finishes.
Workers = tuple[Callable, Callable[[list], Iterator]]


@contextlib.contextmanager
def local_pool(jobs: int) -> Iterator[Workers]:
    # forkserver: the workers fork from a clean process that imports this module once (a fork of this
    # process would inherit a Dask client's or BLAS's threads, and their locks).
    multiprocessing.set_forkserver_preload([__name__])
    _start_fork_server()
    context = multiprocessing.get_context("forkserver")
    pool = concurrent.futures.ProcessPoolExecutor(jobs, mp_context=context)
    try:
        yield pool.submit, concurrent.futures.as_completed
    except BaseException:
        for worker in multiprocessing.active_children():  # interrupted: a bag in flight is not waited for
            worker.terminate()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _start_fork_server() -> None:
    """With Ctrl-C ignored, which the server and its workers inherit: Ctrl-C reaches the whole process
    group, and the parent alone is to handle it (it ends the workers)."""
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        multiprocessing.forkserver.ensure_running()
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def dask_cluster(address: str) -> Iterator[Workers]:
    try:
        import distributed
    except ImportError:
        raise ConfigurationError("--dask needs the distributed package: pip install distributed") from None
    try:
        client = distributed.Client(address, timeout=DASK_CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError, TypeError) as error:  # TypeError: tls:// with no TLS set up, ucx://
        raise ConfigurationError(f"--dask: no Dask scheduler answers at {address} ({error})") from None
    try:
        # pure=False: two runs of one bag (a repeated sweep) are two evaluations, not one cached result.
        yield (lambda function, *args: client.submit(function, *args, pure=False)), distributed.as_completed
    finally:
        client.close()


def evaluate_all(bags: Sequence[pathlib.Path], setup: EvaluationSetup,
                 workers: Workers) -> tuple[list[RunJudgement], dict[str, str]]:
    """The judgements in the order of `bags`, and why each failed run failed; a line per run as it ends."""
    submit, as_completed = workers
    runs = {submit(evaluate_bag, bag, setup): run_name(bag) for bag in bags}
    judged: dict[str, RunJudgement] = {}
    failed: dict[str, str] = {}
    for finished, future in enumerate(as_completed(list(runs)), start=1):
        name = runs[future]
        try:
            judged[name] = future.result()
        except Exception as error:  # a damaged bag, a worker lost: that run fails, the others still count
            failed[name] = str(error) or type(error).__name__
            print(f"[{finished}/{len(runs)}] {name} failed: {failed[name]}", flush=True)
            continue
        print(f"[{finished}/{len(runs)}] {name}: {describe(judged[name])}", flush=True)
    return [judged[run_name(bag)] for bag in bags if run_name(bag) in judged], failed


def describe(judgement: RunJudgement) -> str:
    summary = judgement.summary()

    def metres(key: str) -> str:
        return "-" if summary[key] is None else f"{summary[key]:.3f} m"

    ratio = "-" if summary["rmse_to_bound_ratio"] is None else f"{summary['rmse_to_bound_ratio']:.2f}"
    return (f"RMSE {metres('rmse_m')}, bound RMS {metres('bound_rms_m')}, RMSE/bound {ratio} "
            f"({len(judgement.bound.pairs)} pairs, {summary['n_estimates_scored']} estimates scored)")


def main(argv: Sequence[str] | None = None) -> int:
    arguments, layout = parse_arguments(argv)
    return run_command(PROG, lambda: _evaluate(arguments, layout), output=arguments.output_dir,
                       interrupted="no report written")


def _evaluate(arguments: argparse.Namespace, layout: TopicLayout) -> int:
    check_bags(arguments.bags)
    check_writable(arguments.output_dir / REPORT_JSON, "--output-dir")
    check_report_directory(arguments.output_dir)
    setup = load_setup(arguments, layout)
    workers = (dask_cluster(arguments.dask) if arguments.dask is not None
               else local_pool(min(arguments.jobs, len(arguments.bags))))
    with workers as submit_and_wait:
        judgements, failed = evaluate_all(arguments.bags, setup, submit_and_wait)
    if not judgements:
        print(f"{PROG}: every run failed; no report written", file=sys.stderr)
        return EXIT_FAILED
    # The report is written whole or not at all.
    index = write_report(arguments.output_dir, judgements, title=f"{PROG}: {len(judgements)} run(s)",
                         notes={f"{name} failed": reason for name, reason in failed.items()})
    print(f"report: {index}")
    if failed:
        print(f"{PROG}: {len(failed)} of {len(arguments.bags)} run(s) failed: {', '.join(failed)}", file=sys.stderr)
        return EXIT_FAILED
    return 0


if __name__ == "__main__":
    sys.exit(main())
