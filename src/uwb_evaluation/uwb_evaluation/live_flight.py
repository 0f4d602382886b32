"""A recorded flight through the live graph: `play` → `eskf_node` → `record`, then judged.

Per flight, in a namespace of its own (flights run side by side in one ROS domain): the
installed eskf_node with the flight's anchors, reliable, keep-all inputs (a QoS override: a
node that falls behind queues the samples instead of losing them) taken in stamp order (so
its estimate is the offline replay's however the machine schedules it), `record` of its
odometry, innovations and /diagnostics and of the TDOA and truth the player published, and
`play --profile util` once both listen. When the player is done, the node's diagnostics are
watched until its counters show every IMU sample and TDOA the player published taken (a node
behind real time takes them late), then the recorder and the node are stopped as a
terminal's Ctrl-C would. The MCAP is read back into the estimate, truth and TDOA rows and
judged with `judge_run`, as `uwb-evaluate` judges a replay.
"""

from __future__ import annotations

import pathlib
import threading
import time
from collections.abc import Callable, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace

import numpy as np

from uwb_bag.play_summary import PlaySummary, read_summary
from uwb_bag.reader import BagError, check_readable, read_messages, read_topic_rows
from uwb_common.core.anchors import AnchorConstellation, load_anchors
from uwb_common.core.output_files import remove_previous_recording
from uwb_common.processes import NodeProcess, write_params_file
from uwb_eskf.core.metrics import motion_span_s
from uwb_evaluation.core.judgement import BoundSetup, RunJudgement, Track, judge_run, measured_pairs
from uwb_evaluation.core.node_counters import counters_of, node_reports
from uwb_evaluation.ros.diagnostics_watch import DIAGNOSTICS_TOPIC, DiagnosticsWatch
from uwb_placement.core.environment import Environment

GROUP = "UTIL flights, live graph"
BOUND_LABEL = "LOS bound of the measured pairs"
# UTIL's IMU runs at 1 kHz; eskf_node's diagnostics warn below 80% of the expected rate.
UTIL_IMU_RATE_HZ = 1000.0
# Inputs queue without limit rather than drop (the node catches up after a stall); the
# odometry publisher keeps enough for the recorder to catch up likewise.
_LOSSLESS = {"reliability": "reliable", "history": "keep_all"}
# The node takes IMU and TDOA in stamp order (config.history_length_s) as the replay does, and
# its odometry waits for that order (wait_for_stamp_order), so that every output is the
# replay's. It waits for the other stream up to the longest history the node accepts: a node
# that falls behind takes each subscription's backlog in bursts, and on a loaded machine the
# TDOA reached it over 5 s (of stamps) after the IMU (measured: 5 agents, 2 cores, 3 busy
# processes). The wait costs latency only while a stream stalls.
PLAYBACK_HISTORY_S = 60.0
# How long after the player's end the node may take to have taken every input: a node still
# behind by more has not kept up, and the flight fails with its counts.
CATCH_UP_TIMEOUT_S = 60.0
START_TIMEOUT_S = 30.0
POLL_PERIOD_S = 0.1


class LiveFlightError(RuntimeError):
    """The flight could not be run through the graph, or its recording is incomplete."""


@dataclass(frozen=True)
class LiveRecording:
    """What the recorder captured of one flight."""

    estimate: Track
    truth: Track
    tdoa: np.ndarray  # (m, 5) rows as `Flight.tdoa`
    n_innovations: int
    node_counters: dict[str, int]  # the node's last diagnostics: imu, tdoa, rejected, published
    recoveries: list[dict]  # {"time_s", "cause", "action"}: each recovery the diagnostics named
    wall_time_s: float = 0.0  # from starting the node to the recorder's stop
    played: PlaySummary | None = None  # what the player said it published, and how long it took


def node_parameters(anchors_file: pathlib.Path, namespace: str = "") -> dict:
    """eskf_node's parameters on top of config/eskf.yaml for a UTIL flight in `namespace` ("": none)."""
    prefix = f"/{namespace}" if namespace else ""
    return {"anchors_file": str(anchors_file), "expected_imu_rate_hz": UTIL_IMU_RATE_HZ,
            "history_length_s": PLAYBACK_HISTORY_S, "wait_for_stamp_order": True,
            "qos_overrides": {f"{prefix}/imu": {"subscription": _LOSSLESS},
                              f"{prefix}/tdoa": {"subscription": _LOSSLESS},
                              f"{prefix}/odometry": {"publisher": _LOSSLESS}}}


def run_live_flight(bag: pathlib.Path, anchors_file: pathlib.Path, params_file: pathlib.Path,
                    work_dir: pathlib.Path, namespace: str, rate: float = 1.0,
                    duration_s: float | None = None, cancelled: threading.Event | None = None) -> LiveRecording:
    """Play `bag` (`duration_s` of it, at `rate` × real time) into eskf_node; the recording,
    kept in `work_dir`/recording, read back. Setting `cancelled` stops the processes and
    raises LiveFlightError within a poll period."""
    cancelled = cancelled or threading.Event()
    check_readable(bag)  # a damaged bag fails before any process starts
    work_dir.mkdir(parents=True, exist_ok=True)
    recording = work_dir / "recording"
    remove_previous_recording(recording)  # a rerun of the job into the same folder
    started_s = time.monotonic()
    in_namespace = ["-r", f"__ns:=/{namespace}"]
    node_params = write_params_file(work_dir / "eskf_node.params.yaml", node_parameters(anchors_file, namespace))
    processes: list[NodeProcess] = []
    with DiagnosticsWatch(f"/{namespace}/eskf_node", namespace) as watch:
        try:
            node = NodeProcess("uwb_eskf", "eskf_node", work_dir / "eskf_node.log",
                               params_files=[params_file, node_params], ros_arguments=in_namespace)
            processes.append(node)
            duration = ["--duration", str(duration_s)] if duration_s is not None else []
            # The player waits for the node and for the recorder, which subscribes to `truth` last
            # once it has found the player's publishers.
            player = NodeProcess("uwb_bag", "play", work_dir / "play.log",
                                 arguments=[str(bag), "--profile", "util", "--namespace", namespace, "--rate",
                                            str(rate), *duration, "--wait-for", "imu", "--wait-for", "tdoa",
                                            "--wait-for", "truth", "--wait-timeout", str(START_TIMEOUT_S)])
            processes.append(player)
            recorder = NodeProcess("uwb_bag", "record", work_dir / "record.log", ros_arguments=in_namespace,
                                   arguments=[str(recording), "odometry", "innovations", DIAGNOSTICS_TOPIC, "tdoa",
                                              "truth", "--wait-timeout", str(START_TIMEOUT_S)])
            processes.append(recorder)
            while player.returncode is None:
                if cancelled.wait(POLL_PERIOD_S):
                    raise LiveFlightError("cancelled")
            if player.returncode != 0:
                raise LiveFlightError(f"play failed: {player.last_output_line()}")
            played = read_summary(player.output())
            if played is None:
                raise LiveFlightError("play ended without its summary of what it published")
            _wait_until_inputs_taken(watch, played.published, f"/{namespace}", cancelled)
            if recorder.stop() != 0:
                raise LiveFlightError(f"record failed: {recorder.last_output_line()}")
        finally:
            for process in reversed(processes):
                process.stop()
    return replace(read_recording(recording, namespace), wall_time_s=time.monotonic() - started_s, played=played)


def _wait_until_inputs_taken(watch: DiagnosticsWatch, published: dict[str, int], prefix: str,
                             cancelled: threading.Event) -> None:
    """Until the node's counters show every IMU sample and TDOA of `published` ({topic: count})
    taken; LiveFlightError naming the counts when it does not come to that."""
    expected = {name: published.get(f"{prefix}/{name}", 0) for name in ("imu", "tdoa")}
    counters = watch.wait_for(lambda counted: all(counted[name] >= n for name, n in expected.items()),
                              CATCH_UP_TIMEOUT_S, cancelled)
    if cancelled.is_set():
        raise LiveFlightError("cancelled")
    if counters is None:
        counted = watch.counters or {}
        raise LiveFlightError(f"eskf_node had not taken what play published {CATCH_UP_TIMEOUT_S:g} s after its end: "
                              + ", ".join(f"{name} {counted.get(name, 'none')} of {n}" for name, n in expected.items()))


def read_recording(recording: pathlib.Path, namespace: str) -> LiveRecording:
    """The estimate, truth and TDOA rows of a recording made by `run_live_flight`, and the
    node's counters from its last diagnostics."""
    prefix = f"/{namespace}"
    rows = read_topic_rows(recording, [f"{prefix}/odometry", f"{prefix}/truth", f"{prefix}/tdoa"])
    counters, recoveries, n_innovations = _diagnostics_and_innovations(recording, prefix)
    recorded = {"odometry": len(rows[f"{prefix}/odometry"]), "tdoa": len(rows[f"{prefix}/tdoa"])}
    # Both subscribed to what the node received or published: a difference is a lost message.
    lost = {name: counters[name] - count for name, count in recorded.items() if counters[name] != count}
    if lost:
        raise LiveFlightError("the recording differs from what eskf_node counted: "
                              + ", ".join(f"{name} {difference:+d}" for name, difference in lost.items()))
    return LiveRecording(Track.from_rows(rows[f"{prefix}/odometry"]), Track.from_rows(rows[f"{prefix}/truth"]),
                         rows[f"{prefix}/tdoa"], n_innovations, counters, recoveries)


def _diagnostics_and_innovations(recording: pathlib.Path, prefix: str) -> tuple[dict[str, int], list[dict], int]:
    """The node's counters in its last diagnostics, the recoveries they named (the last of each
    period: more than one in a second shows as the count only), and the innovations recorded."""
    node_name = f"{prefix}/eskf_node"
    latest: dict[str, dict[str, str]] = {}
    recoveries: dict[tuple, dict] = {}
    diagnostics, counts = read_messages(recording, [DIAGNOSTICS_TOPIC])
    for _, _, message in diagnostics:
        reports = node_reports(message.status, node_name)
        latest.update(reports)
        for values in reports.values():
            if "last recovery at (s)" in values:
                event = {"time_s": float(values["last recovery at (s)"]),
                         "cause": values["last recovery cause"], "action": values["last recovery action"]}
                recoveries[tuple(event.values())] = event
    n_innovations = counts.get(f"{prefix}/innovations", 0)
    counters = counters_of(latest)
    if counters is None:
        raise LiveFlightError(f"no diagnostics from {node_name} with its counters were recorded")
    return counters, list(recoveries.values()), n_innovations


def judge_live_flight(name: str, recording: LiveRecording, anchors: AnchorConstellation, environment: Environment,
                      sigma_m: float) -> RunJudgement:
    """The recording judged over the flight's motion span, against the LOS bound of the pairs
    it measured with σ = `sigma_m`."""
    truth = recording.truth
    span = motion_span_s(truth.time_s, truth.position_m[:, 2]) if truth.time_s.size else None
    if span is None:
        raise BagError("the truth never leaves the ground (or is missing): there is no motion span to judge")
    bound = BoundSetup(environment, anchors, measured_pairs(recording.tdoa, anchors), sigma_m, BOUND_LABEL)
    return judge_run(name, GROUP, recording.estimate, truth, span, bound, recording.tdoa,
                     n_tdoa_rejected=recording.node_counters["rejected"], recoveries=recording.recoveries)


@dataclass(frozen=True)
class FlightOutcome:
    name: str
    judgement: RunJudgement | None
    recording: LiveRecording | None
    error: str | None  # why the flight has no judgement


def run_live_flights(bags: Mapping[str, pathlib.Path], anchors_file: pathlib.Path, params_file: pathlib.Path,
                     environment: Environment, sigma_m: float, work_dir: pathlib.Path, rate: float,
                     concurrency: int, on_done: Callable[[FlightOutcome], None]) -> list[FlightOutcome]:
    """Every flight of `bags` ({name: bag}) through the live graph, `concurrency` at a time (each
    in namespace flight_<k>), judged; `on_done` hears of each as it ends. A flight that fails is
    an outcome with its error; the others still run."""
    anchors = load_anchors(anchors_file)
    cancelled = threading.Event()

    def run(index: int, name: str) -> FlightOutcome:
        try:
            recording = run_live_flight(bags[name], anchors_file, params_file, work_dir / name, f"flight_{index}",
                                        rate, cancelled=cancelled)
            outcome = FlightOutcome(name, judge_live_flight(name, recording, anchors, environment, sigma_m),
                                    recording, None)
        except (LiveFlightError, BagError) as error:
            outcome = FlightOutcome(name, None, None, str(error))
        on_done(outcome)
        return outcome

    with ThreadPoolExecutor(max_workers=concurrency) as pool:
        futures = [pool.submit(run, index, name) for index, name in enumerate(bags)]
        try:
            return [future.result() for future in futures]
        except BaseException:  # Ctrl-C: no new flight starts; the running ones stop their processes
            cancelled.set()
            for future in futures:
                future.cancel()
            raise
