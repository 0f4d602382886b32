"""Offline estimation of a recorded flight: read, estimate, report, write the estimate bag.

What `replay` runs (uwb_eskf.replay is its command line), and what every other program that
replays recordings uses: `uwb-evaluate`, the main job, the benchmarks. Also the options such
a program asks for (`add_recording_arguments`) and the params file reader (`load_config`).
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import json
import pathlib
import time
from dataclasses import asdict, dataclass

import numpy as np
import yaml

from uwb_bag.reader import UTIL_LAYOUT, Flight, TopicLayout, project_layout, read_flight
from uwb_common.core.anchors import AnchorConstellation, anchors_yaml
from uwb_common.core.arguments import path_argument, topic_argument
from uwb_common.core.errors import ConfigurationError
from uwb_common.core.imu import ACCEL_UNITS_TO_M_S2, GYRO_UNITS_TO_RAD_S
from uwb_common.core.yaml_files import node_section_key, read_node_parameters
from uwb_eskf.core.config import PARAMS_FILE_NODE, EskfConfig
from uwb_eskf.core.estimator import UwbImuEstimator
from uwb_eskf.core.input_checks import no_estimate_reason, recording_problems
from uwb_eskf.core.measurements import recorded_stream
from uwb_eskf.core.metrics import evaluate
from uwb_eskf.core.records import Innovation
from uwb_eskf.core.runner import MeasurementRunner, Step
from uwb_eskf.node_settings import SHELL_PARAMETER_NAMES
from uwb_eskf.output_bag import RunDescription, write_estimate_bag

# The workspace's config/eskf.yaml as installed with the package.
INSTALLED_PARAMS = "package://uwb_eskf/config/eskf.yaml"
# Report entries the estimate bag also carries as MCAP metadata (the whole report is attached).
SUMMARY_KEYS = ("n_imu", "n_tdoa", "n_tdoa_rejected", "initialised_at_s", "duration_s", "rmse_m", "rmse_motion_m",
                "p95_error_m", "diverged")
ESTIMATE_TOPIC = "/eskf/odometry"
INNOVATION_TOPIC = "/eskf/innovations"


@dataclass
class Trajectory:
    """Estimates sampled at the output rate, in the state's frames."""

    time_s: np.ndarray  # (n,)
    state: np.ndarray  # (n, 16): p (3), v (3), q w-first (4), b_a (3), b_ω (3)
    covariance: np.ndarray  # (n, 15, 15)
    rate_rad_s: np.ndarray  # (n, 3): the last IMU rate less the gyro bias, body frame
    arrival_ns: np.ndarray  # (n,) int64: arrival (log time) of the IMU sample each estimate follows


class RecordingMismatchError(ConfigurationError):
    """The recording cannot be what the arguments say (units, anchors, frames)."""


def load_config(path: pathlib.Path) -> EskfConfig:
    """EskfConfig from a ROS params file (`/**/eskf_node: ros__parameters: ...`); the node
    shell's parameters in it (topics, frames, rates) are known and left alone."""
    return EskfConfig.from_parameters(read_node_parameters(path, PARAMS_FILE_NODE), str(path),
                                      other_names=SHELL_PARAMETER_NAMES)


def run_estimator(flight: Flight, estimator: UwbImuEstimator,
                  output_rate_hz: float) -> tuple[Trajectory, list[Innovation], np.ndarray]:
    """Feed IMU and TDOA in the order they were recorded: the estimate sampled at
    `output_rate_hz`, every TDOA update, and the arrival time (ns) of the measurement each
    output and update came with (the log time it gets in the estimate bag: when a live node
    would have published it; the end of the recording for what the history held)."""
    runner = MeasurementRunner(estimator, output_rate_hz)
    outputs, arrivals_ns = [], []
    innovations, innovation_arrivals_ns = [], []

    def collect(step: Step, arrival_ns: int) -> None:
        if step.outputs:
            outputs.extend(step.outputs)
            arrivals_ns.extend([arrival_ns] * len(step.outputs))
        if step.innovations:
            innovations.extend(step.innovations)
            innovation_arrivals_ns.extend([arrival_ns] * len(step.innovations))

    arrival_ns = 0
    for arrival_ns, measurement in recorded_stream(flight.imu, flight.tdoa, flight.imu_arrival_ns,
                                                   flight.tdoa_arrival_ns):
        collect(runner.add(measurement), arrival_ns)
    collect(runner.flush(), arrival_ns)
    trajectory = Trajectory(np.array([o.time_s for o in outputs]), np.array([o.state for o in outputs]).reshape(-1, 16),
                            np.array([o.covariance for o in outputs]).reshape(-1, 15, 15),
                            np.array([o.rate_rad_s for o in outputs]).reshape(-1, 3),
                            np.array(arrivals_ns, dtype=np.int64))
    return trajectory, innovations, np.array(innovation_arrivals_ns, dtype=np.int64)


def build_report(flight: Flight, estimator: UwbImuEstimator, innovations: list[Innovation],
                 trajectory: Trajectory) -> dict:
    counters = estimator.counters
    pairs = sorted(set(counters.pair_accepted) | set(counters.pair_rejected))
    report = {
        "estimate_topic": ESTIMATE_TOPIC,
        "innovation_topic": INNOVATION_TOPIC,
        "n_imu": counters.imu,
        "n_tdoa": counters.tdoa,
        "n_tdoa_accepted": counters.tdoa_accepted,
        "n_tdoa_full_weight": counters.tdoa_full_weight,
        "n_tdoa_rejected": counters.tdoa_rejected,
        "n_estimates": len(trajectory.time_s),
        "initialised_at_s": estimator.initialised_at_s,
        "skipped": counters.skipped(),
        "imu_gaps": counters.imu_gaps,
        "imu_time_jumps": counters.imu_time_jumps,
        "zero_velocity_updates": counters.zero_velocity_updates,
        "pairs": {f"{a}-{b}": {"accepted": counters.pair_accepted[(a, b)], "rejected": counters.pair_rejected[(a, b)]}
                  for a, b in pairs},
        "recovery_events": [asdict(event) for event in estimator.recoveries],
        "longest_unfused": None if estimator.longest_unfused is None else asdict(estimator.longest_unfused),
        "nis": _nis_stats(innovations),
        "duration_s": _duration_s(flight),
    }
    if flight.truth is not None and len(trajectory.time_s):
        report.update(evaluate(trajectory.time_s, trajectory.state[:, :3], trajectory.covariance[:, :3, :3],
                               flight.truth, arrival_ns=trajectory.arrival_ns,
                               truth_arrival_ns=flight.truth_arrival_ns))
    return report


def add_timing(report: dict, stage_ends_s: list[float]) -> None:
    """Wall time per stage (read, estimate, write: as many as have ended) and the realtime factor."""
    report["stage_times_s"] = {stage: float(duration_s) for stage, duration_s in
                               zip(("read", "estimate", "write"), np.diff(stage_ends_s), strict=False)}
    report["wall_time_s"] = wall_time_s = stage_ends_s[-1] - stage_ends_s[0]
    report["realtime_factor"] = report["duration_s"] / wall_time_s if wall_time_s > 0 else None


def describe_run(report: dict, config: EskfConfig, anchors: AnchorConstellation) -> RunDescription:
    """The estimate bag's own account of the run: key figures as metadata; the report (as
    it stood before the bag was written), the parameters as a params file and the anchors
    as attachments."""
    summary = {key: str(report.get(key)) for key in SUMMARY_KEYS if key in report}
    parameters = yaml.safe_dump({node_section_key(PARAMS_FILE_NODE): {"ros__parameters": config.to_parameters()}},
                                sort_keys=False)
    return RunDescription(
        metadata={"uwb_eskf.replay": summary},
        attachments=(("report.json", "application/json", json.dumps(report, indent=2).encode()),
                     ("eskf.yaml", "application/yaml", parameters.encode()),
                     ("anchors.yaml", "application/yaml", anchors_yaml(anchors, f"from {anchors.source}").encode())),
    )


def _nis_stats(innovations: list[Innovation]) -> dict:
    """NIS r²/S of every update, and of those fused at full weight (χ²(1) for a consistent
    filter, truncated at the full-weight threshold)."""
    if not innovations:
        return {"mean": None, "median": None, "mean_full_weight": None}
    nis = np.array([innovation.nis for innovation in innovations])
    full = np.array([innovation.weight == 1.0 for innovation in innovations])
    return {"mean": float(nis.mean()), "median": float(np.median(nis)),
            "mean_full_weight": float(nis[full].mean()) if full.any() else None, "dof": 1}


def _duration_s(flight: Flight) -> float:
    """The recording's length (s): by its log times, which a clock reset does not fold back."""
    if flight.imu_arrival_ns is not None and len(flight.imu_arrival_ns) + len(flight.tdoa_arrival_ns):
        log_times_ns = np.concatenate([flight.imu_arrival_ns, flight.tdoa_arrival_ns])
        return float(log_times_ns.max() - log_times_ns.min()) * 1e-9
    stamps = [array[:, 0] for array in (flight.imu, flight.tdoa) if len(array)]
    if not stamps:
        return 0.0
    finite = np.concatenate(stamps)
    finite = finite[np.isfinite(finite)]
    return float(finite.max() - finite.min()) if finite.size else 0.0


def replay(bags: list[pathlib.Path], anchors: AnchorConstellation, config: EskfConfig, layout: TopicLayout,
           output: pathlib.Path | None, output_rate_hz: float, child_frame_id: str,
           output_name: str | None = None) -> tuple[dict, Trajectory, Flight]:
    """Read, estimate, and write the output
    bag (its .mcap named `output_name`, default the directory's); the report's wall time
    covers all three."""
    with _cyclic_gc_paused():
        stage_ends_s = [time.perf_counter()]
        flight = read_flight(bags, layout)
        problems = recording_problems(flight.imu, flight.tdoa, flight.truth, anchors)
        if problems:
            raise RecordingMismatchError("; ".join(problems))
        stage_ends_s.append(time.perf_counter())
        estimator = UwbImuEstimator(config, anchors)
        trajectory, innovations, innovation_arrivals_ns = run_estimator(flight, estimator, output_rate_hz)
        stage_ends_s.append(time.perf_counter())
        report = build_report(flight, estimator, innovations, trajectory)
        if not len(trajectory.time_s):
            report["no_estimate_reason"] = no_estimate_reason(estimator, anchors)
        add_timing(report, stage_ends_s)
        if output is not None:
            write_estimate_bag(output, trajectory, innovations, innovation_arrivals_ns, anchors.frame_id,
                               child_frame_id, ESTIMATE_TOPIC, INNOVATION_TOPIC, describe_run(report, config, anchors),
                               file_stem=output_name)
        stage_ends_s.append(time.perf_counter())
    add_timing(report, stage_ends_s)
    return report, trajectory, flight


@contextlib.contextmanager
def _cyclic_gc_paused():
    """The replay builds a few hundred thousand small containers that all live until the
    end; the cyclic collector would scan them again and again (≈ a third of the wall time)
    without ever freeing one."""
    collecting = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if collecting:
            gc.enable()


def add_recording_arguments(parser: argparse.ArgumentParser) -> None:
    """--anchors, --params and the topic layout (--profile, topic names, IMU units): what any tool
    that replays recordings asks for; `recording_layout` reads the layout back."""
    parser.add_argument("--anchors", required=True, type=path_argument, help="anchor constellation YAML")
    parser.add_argument("--params", default=INSTALLED_PARAMS,
                        help="ROS params file with eskf_node parameters, a path or package://<package>/<path> "
                             "(default: the installed config/eskf.yaml)")
    parser.add_argument("--profile", choices=("util", "project"), default="project",
                        help="util: /tdoa_data cf_msgs/Tdoa, /imu_data in g and deg/s, /pose_data truth")
    parser.add_argument("--tdoa-topic", default="/tdoa", type=topic_argument,
                        help="project profile: uwb_tdoa_msgs/Tdoa topic")
    parser.add_argument("--imu-topic", default="/imu", type=topic_argument,
                        help="project profile: SI sensor_msgs/Imu topic")
    parser.add_argument("--truth-topic", type=topic_argument,
                        help="project profile: PoseStamped/PoseWithCovarianceStamped truth topic")
    parser.add_argument("--imu-accel-unit", choices=sorted(ACCEL_UNITS_TO_M_S2), default="m/s^2",
                        help="project profile: unit of the IMU's linear_acceleration")
    parser.add_argument("--imu-gyro-unit", choices=sorted(GYRO_UNITS_TO_RAD_S), default="rad/s",
                        help="project profile: unit of the IMU's angular_velocity")


def recording_layout(parser: argparse.ArgumentParser, arguments: argparse.Namespace) -> TopicLayout:
    """The layout `add_recording_arguments`' options name (parser.error when one topic is named twice)."""
    named_by: dict[str, str] = {}  # one topic cannot be read as two of the recording's streams
    for option in ("--tdoa-topic", "--imu-topic", "--truth-topic"):
        topic = getattr(arguments, option[2:].replace("-", "_"))
        if topic in named_by:
            parser.error(f"{named_by[topic]} and {option} both name {topic}")
        if topic is not None:
            named_by[topic] = option
    if arguments.profile == "util":
        return UTIL_LAYOUT
    return project_layout(arguments.tdoa_topic, arguments.imu_topic, arguments.truth_topic,
                          ACCEL_UNITS_TO_M_S2[arguments.imu_accel_unit], GYRO_UNITS_TO_RAD_S[arguments.imu_gyro_unit])
