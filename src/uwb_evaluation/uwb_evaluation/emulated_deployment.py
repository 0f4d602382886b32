"""An emulated deployment: handhelds walk a designed layout, live through driver and filter, judged.

One `handheld_emulator` plays every agent (its sniffer on a pty, its IMU on agent_i/imu);
per agent, in namespace agent_i: `lps_driver_node` (config/lps_driver.yaml, then the agent's
port, the designed anchors and imu_source none), `eskf_node` (config/eskf.yaml, then the
designed anchors, the route's initial heading as initial_yaw_rad: the walker starts facing
along the route, as an operator would set it) and `record` of its odometry and TDOA. When
the emulator has walked every route the recorders are stopped, the recordings and the truth
files read back and each agent judged over its walk against the design's bound. Whether the
machine kept up is measured beside it: what each agent's filter took of its inputs (its
/diagnostics counters once it stopped counting: of the emulator's IMU samples, and the TDOA
too late for its history), its odometry lag (the recorder's receive time less the IMU stamp,
both the host's wall clock), the CPU of its driver and filter, and how far behind its
schedule the emulator itself ran (it stamps the IMU with the schedule: a late emulator feeds
every graph late) and how many samples it dropped for being later than its `--max-late-s`.
An agent with more than MAX_LATE_OUTPUT_SHARE of its odometry later than eskf_node's
`max_output_lag_s`, or forecast further than that past the TDOA its filter had fused (its own
count: dead reckoning over IMU held for a TDOA stream that late), or whose filter missed
more than MAX_MISSED_INPUT_SHARE of its inputs (lost in DDS while it was busy, or too late for
its history), ran behind real time; so did every agent when the emulator dropped samples or
ran more than MAX_EMULATOR_LATE_S behind on average (its late TDOA are stamped late, its IMU
not).

`launch` is a `uwb_common.processes.ProcessLauncher`: the pytest fixture `launch_node` (logs
printed on failure) or a script's own.
"""

from __future__ import annotations

import json
import math
import pathlib
import re
import threading
import time
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field

import numpy as np
import yaml

from uwb_bag.reader import read_topic_rows_and_log_times
from uwb_common.core.anchors import AnchorConstellation, load_anchors
from uwb_common.core.output_files import remove_previous_recording
from uwb_common.processes import NodeProcess, cpu_seconds_by_process_group
from uwb_evaluation.core.judgement import BoundSetup, RunJudgement, Track, judge_run
from uwb_evaluation.core.routes import route_from_environment
from uwb_evaluation.ros.diagnostics_watch import DiagnosticsWatch
from uwb_evaluation.ros.handheld_emulator import DEFAULT_MAX_LATE_S, namespace
from uwb_placement.core.environment import load_environment

GROUP = "emulated deployment"
BOUND_LABEL = "the design's bound"
START_TIMEOUT_S = 30.0  # the drivers, filters and recorders to come up
# The emulator to compute every route's receptions before its "ready": 9 s of CPU for five
# routes here, and a part of a core on a machine two times slower and busy.
READY_TIMEOUT_S = 120.0
FINAL_MESSAGES_WAIT_S = 0.5  # the last odometry to reach the recorders after the filters settled
SETTLE_TIMEOUT_S = 30.0  # a filter behind real time to take what is queued for it after the walk
# A filter that missed more of its inputs than this did not estimate what the replay of its
# inputs would: its RMSE is the loaded machine's.
MAX_MISSED_INPUT_SHARE = 0.01
# Odometry later than eskf_node's max_output_lag_s, or forecast further than that past its fused
# TDOA, is IMU dead reckoning over TDOA still queued: more than this share of it, and the RMSE is
# that of the forecasts, not the filter's.
MAX_LATE_OUTPUT_SHARE = 0.05

# (package, executable, parameters=None, params_files=(), ros_arguments=(), arguments=()) -> NodeProcess
Launch = Callable[..., NodeProcess]
CPU_SAMPLE_PERIOD_S = 0.5
# An emulator this late on average skews each agent's TDOA stamps by about as much against its
# IMU's: 7 cm at walking speed (1.4 m/s), a tenth of an agent's RMSE added in quadrature at 0.3 m.
MAX_EMULATOR_LATE_S = 0.05


class DeploymentError(RuntimeError):
    """The deployment could not be run through the graph."""


@dataclass(frozen=True)
class Design:
    """A placement design: its anchors (file and constellation), the pairs it was optimised for, σ."""

    anchors_file: pathlib.Path
    anchors: AnchorConstellation
    pairs: list[tuple[int, int]]
    sigma_m: float

    @classmethod
    def load(cls, anchors_file: pathlib.Path, report_file: pathlib.Path) -> Design:
        """From `placement optimize --output ANCHORS --report REPORT`."""
        report = json.loads(pathlib.Path(report_file).read_text())
        return cls(pathlib.Path(anchors_file), load_anchors(anchors_file),
                   [tuple(map(int, pair)) for pair in report["pairs"]], float(report["sigma_m"]))


@dataclass(frozen=True)
class OutputLag:
    """How late an agent's odometry reached its recorder (s): median, 99th percentile, largest,
    and the share later than `late_after_s`."""

    median_s: float
    p99_s: float
    max_s: float
    late_share: float
    late_after_s: float

    @classmethod
    def of(cls, stamps_s: np.ndarray, received_ns: np.ndarray, late_after_s: float) -> OutputLag | None:
        if not stamps_s.size:
            return None
        lag_s = received_ns * 1e-9 - stamps_s
        return cls(float(np.median(lag_s)), float(np.percentile(lag_s, 99)), float(lag_s.max()),
                   float(np.mean(lag_s > late_after_s)), late_after_s)

    def describe(self) -> str:
        return (f"odometry {self.median_s:.3f} s late (median), {self.p99_s:.3f} s p99, {self.max_s:.3f} s max, "
                f"{self.late_share:.0%} later than {self.late_after_s:g} s")


@dataclass(frozen=True)
class EmulatorSchedule:
    """How the emulator kept its schedule: mean and largest lag behind it (s), and the samples
    it dropped for being too late, of those it was to play."""

    mean_late_s: float = 0.0
    largest_late_s: float = 0.0
    dropped: int = 0
    given: int = 0

    PATTERN = re.compile(r"([0-9.]+) s behind schedule on average, at most ([0-9.]+) s; dropped ([0-9]+) of "
                         r"([0-9]+) samples")

    @classmethod
    def parse(cls, output: str) -> EmulatorSchedule | None:
        """From handheld_emulator's last line ("routes walked, X s behind schedule on average,
        at most Y s; dropped D of N samples …"); None when it has none."""
        match = cls.PATTERN.search(output)
        if match is None:
            return None
        return cls(float(match.group(1)), float(match.group(2)), int(match.group(3)), int(match.group(4)))

    @property
    def behind(self) -> bool:
        return self.mean_late_s > MAX_EMULATOR_LATE_S or self.dropped > 0

    def describe(self) -> str:
        dropped = f", dropped {self.dropped} of {self.given} samples as too late" if self.dropped else ""
        return (f"the emulator {self.mean_late_s:.3f} s behind its schedule on average, at most "
                f"{self.largest_late_s:.3f} s{dropped}")


@dataclass(frozen=True)
class InputsTaken:
    """What an agent's eskf_node took of its inputs: of the emulator's IMU samples (the emulator
    starts once the filter subscribes, so every one should reach it), and how many of the TDOA
    it took came too late for its history. Its TDOA queue holds longer than its IMU queue: a
    filter that lost TDOA in DDS lost IMU samples first."""

    imu_sent: int
    imu_taken: int
    tdoa_taken: int
    tdoa_stale: int

    @property
    def missed_share(self) -> float:
        return (max(self.imu_sent - self.imu_taken, 0) + self.tdoa_stale) / max(self.imu_sent + self.tdoa_taken, 1)

    def describe(self) -> str:
        return (f"eskf_node took {self.imu_taken} of {self.imu_sent} IMU samples and {self.tdoa_taken} TDOA "
                f"({self.tdoa_stale} too late for its history)")


@dataclass(frozen=True)
class LongForecasts:
    """How many of the odometry messages an agent's eskf_node published were forecast further
    than its `max_output_lag_s` past the TDOA it had fused (its counters): published on time,
    but the IMU's dead reckoning over a TDOA stream that late."""

    published: int
    beyond_lag: int
    lag_s: float

    @property
    def share(self) -> float:
        return self.beyond_lag / max(self.published, 1)

    def describe(self) -> str:
        return f"{self.share:.0%} of its odometry forecast more than {self.lag_s:g} s past its fused TDOA"


@dataclass(frozen=True)
class AgentResult:
    namespace: str
    route: str
    judgement: RunJudgement
    output_lag: OutputLag | None = None  # None: no odometry
    cpu_cores: dict[str, float] = field(default_factory=dict)  # its driver's and filter's CPU s per wall s
    emulator: EmulatorSchedule = EmulatorSchedule()
    inputs: InputsTaken | None = None  # None: eskf_node reported no counters
    forecasts: LongForecasts | None = None  # None: eskf_node reported no counters

    @property
    def behind_real_time(self) -> bool:
        return (self.emulator.behind or self.inputs is None or self.inputs.missed_share > MAX_MISSED_INPUT_SHARE
                or (self.output_lag is not None and self.output_lag.late_share > MAX_LATE_OUTPUT_SHARE)
                or (self.forecasts is not None and self.forecasts.share > MAX_LATE_OUTPUT_SHARE))

    def machine_line(self) -> str:
        """Whether the machine kept up with this agent, in words."""
        cpu = ", ".join(f"{name} {share:.2f}" for name, share in self.cpu_cores.items())
        inputs = "eskf_node reported no counters" if self.inputs is None else self.inputs.describe()
        state = "fell behind real time" if self.behind_real_time else "kept up"
        odometry = "no odometry" if self.output_lag is None else self.output_lag.describe()
        forecasts = "" if self.forecasts is None else f", {self.forecasts.describe()}"
        return f"{state}: {odometry}{forecasts}; {inputs}; {self.emulator.describe()}; CPU {cpu}"


@dataclass(frozen=True)
class DeploymentResult:
    agents: list[AgentResult]
    # Per executable, processes summed: CPU s per wall s from the graph's start to the walk's end.
    cpu_share: dict[str, float]
    wall_time_s: float  # from the graph's start (the emulator's "ready") to the emulator's exit


def run_emulated_deployment(environment_file: pathlib.Path, design: Design, routes: Sequence[str],
                            work_dir: pathlib.Path, launch: Launch, *, eskf_params: pathlib.Path,
                            driver_params: pathlib.Path, imu_rate_hz: float = 420.0, hold_s: float = 5.0,
                            seed: int = 0) -> DeploymentResult:
    """Walk `routes` (one agent each) through the live graph, each agent's nodes on these params
    files (`eskf_node`, `lps_driver_node`); every agent judged. The caller stops what `launch`
    started (the fixture does; `ProcessLauncher.stop_all` for a script)."""
    environment = load_environment(environment_file)
    lever_arm_m = _eskf_parameters(eskf_params)["lever_arm_m"]
    with ExitStack() as watching:
        # Before the emulator: its wait for the graph starts at its "ready", and a context each
        # takes this (maybe loaded) process a while.
        watches = [watching.enter_context(DiagnosticsWatch(f"/{namespace(index)}/eskf_node", namespace(index)))
                   for index in range(len(routes))]
        emulator = launch("uwb_evaluation", "handheld_emulator", arguments=[
            "--environment", str(environment_file), "--anchors", str(design.anchors_file),
            *(argument for route in routes for argument in ("--route", route)),
            "--link", str(work_dir / "lps_{index}"), "--truth", str(work_dir / "truth_{index}.jsonl"),
            "--imu-rate-hz", str(imu_rate_hz), "--hold-s", str(hold_s), "--lever-arm-m", *map(str, lever_arm_m),
            "--wait-timeout-s", str(START_TIMEOUT_S), "--seed", str(seed)])
        emulator.wait_for_output(f"ready {namespace(len(routes) - 1)}", READY_TIMEOUT_S)
        return _walk(environment, design, routes, (eskf_params, driver_params), work_dir, launch, imu_rate_hz,
                     hold_s, emulator, watches)


def _walk(environment, design: Design, routes: Sequence[str], params_files: tuple[pathlib.Path, pathlib.Path],
          work_dir: pathlib.Path, launch: Launch, imu_rate_hz: float, hold_s: float, emulator: NodeProcess,
          watches: list[DiagnosticsWatch]) -> DeploymentResult:
    """The graph of every agent, the walk, each filter's counters once it has settled, the judgement."""
    started_s, cpu_before_s = time.monotonic(), cpu_seconds_by_process_group()  # the emulator's reception work
    eskf_file, driver_file = params_files
    recorders, processes = [], {"handheld_emulator": [emulator]}
    for index, route in enumerate(routes):
        in_namespace = ["-r", f"__ns:=/{namespace(index)}"]
        heading_rad = route_from_environment(environment, route, hold_s).initial_heading_rad()
        processes.setdefault("lps_driver_node", []).append(launch(
            "lps_driver", "lps_driver_node", params_files=[driver_file], ros_arguments=in_namespace,
            parameters={"port": str(work_dir / f"lps_{index}"), "imu_source": "none",
                        "anchors_file": str(design.anchors_file)}))
        processes.setdefault("eskf_node", []).append(launch(
            "uwb_eskf", "eskf_node", params_files=[eskf_file], ros_arguments=in_namespace,
            parameters={"anchors_file": str(design.anchors_file), "initial_yaw_rad": heading_rad,
                        "expected_imu_rate_hz": imu_rate_hz}))
        remove_previous_recording(work_dir / f"recording_{index}")  # a rerun of the job into the same folder
        recorders.append(launch("uwb_bag", "record", ros_arguments=in_namespace, arguments=[
            str(work_dir / f"recording_{index}"), "odometry", "tdoa", "--wait-timeout", str(START_TIMEOUT_S)]))
    processes["record"] = recorders
    walk_s = max(route_from_environment(environment, route, hold_s).duration_s for route in routes)
    # The graph's start (the emulator waits START_TIMEOUT_S for it), the walk, which a machine
    # short of CPU cannot make later than the emulator's --max-late-s, and as long again to exit.
    cpu_shares = _wait_measuring_cpu(emulator, processes, started_s, cpu_before_s,
                                     2 * START_TIMEOUT_S + walk_s + DEFAULT_MAX_LATE_S)
    if emulator.returncode != 0:
        raise DeploymentError(f"handheld_emulator exited {emulator.returncode}: {emulator.last_output_line()}")
    wall_time_s = time.monotonic() - started_s
    never = threading.Event()
    counters = [watch.wait_until_settled(("imu", "tdoa"), SETTLE_TIMEOUT_S, never) or watch.counters
                for watch in watches]
    time.sleep(FINAL_MESSAGES_WAIT_S)
    for recorder in recorders:
        if recorder.stop() != 0:
            raise DeploymentError(f"record failed: {recorder.last_output_line()}")
    max_output_lag_s = float(_eskf_parameters(eskf_file).get("max_output_lag_s", math.inf))
    schedule = EmulatorSchedule.parse(emulator.output())
    if schedule is None:
        raise DeploymentError(f"handheld_emulator did not say how late it ran: {emulator.last_output_line()}")
    agents = [judge_agent(index, route, work_dir, environment, design,
                          {name: cpu_shares[name][index] for name in ("lps_driver_node", "eskf_node")},
                          max_output_lag_s, schedule, counters[index]) for index, route in enumerate(routes)]
    return DeploymentResult(agents, {name: sum(shares) for name, shares in cpu_shares.items()}, wall_time_s)


def judge_agent(index: int, route: str, work_dir: pathlib.Path, environment, design: Design,
                cpu_cores: dict[str, float], max_output_lag_s: float, emulator: EmulatorSchedule,
                counters: dict[str, int] | None) -> AgentResult:
    """Agent `index`'s recording and truth, judged over its walk against the design's bound;
    `counters` are its filter's last (None: it reported none)."""
    prefix = f"/{namespace(index)}"
    rows, received_ns = read_topic_rows_and_log_times(work_dir / f"recording_{index}",
                                                      [f"{prefix}/odometry", f"{prefix}/tdoa"])
    truth, walk_span_s = read_truth(work_dir / f"truth_{index}.jsonl")
    bound = BoundSetup(environment, design.anchors, design.pairs, design.sigma_m, BOUND_LABEL)
    judgement = judge_run(f"{route} ({namespace(index)})", GROUP, Track.from_rows(rows[f"{prefix}/odometry"]),
                          truth, walk_span_s, bound, rows[f"{prefix}/tdoa"])
    odometry = f"{prefix}/odometry"
    inputs = None if counters is None else InputsTaken(truth.time_s.size, counters["imu"], counters["tdoa"],
                                                       counters["stale"])
    forecasts = None if counters is None else LongForecasts(counters["odometry"], counters["long_forecasts"],
                                                            max_output_lag_s)
    lag = OutputLag.of(rows[odometry][:, 0], received_ns[odometry], max_output_lag_s)
    return AgentResult(namespace(index), route, judgement, lag, cpu_cores, emulator, inputs, forecasts)


def read_truth(path: pathlib.Path) -> tuple[Track, tuple[float, float]]:
    """The IMU's true track (host-clock stamps) and the walk's span of a handheld_emulator truth file."""
    with open(path) as lines:
        header = json.loads(next(lines))
        samples = [json.loads(line) for line in lines]
    rows = np.array([[sample["host_time_s"], *sample["position_m"]] for sample in samples], float).reshape(-1, 4)
    start_s, end_s = header["walk_span_host_time_s"]
    return Track.from_rows(rows), (float(start_s), float(end_s))


def _eskf_parameters(path: pathlib.Path) -> dict:
    document = yaml.safe_load(path.read_text())
    return next(iter(document.values()))["ros__parameters"]


def _wait_measuring_cpu(emulator: NodeProcess, processes: dict[str, list[NodeProcess]], started_s: float,
                        cpu_before_s: dict[int, float], timeout_s: float) -> dict[str, list[float]]:
    """Wait for the emulator to exit; the CPU share of each process of each executable (CPU s
    per wall s since `started_s`, less what it had used by then: `cpu_before_s` by process
    group) at the last look before it did (an exited process has none left to read)."""
    deadline = time.monotonic() + timeout_s
    share: dict[str, list[float]] = {name: [0.0] * len(group) for name, group in processes.items()}
    while emulator.returncode is None:
        if time.monotonic() > deadline:
            raise DeploymentError(f"handheld_emulator still running after {timeout_s:.0f} s")
        elapsed_s = time.monotonic() - started_s
        cpu_s = cpu_seconds_by_process_group()  # one pass: one per process cost a quarter of a core
        share = {name: [(cpu_s.get(process.pid, 0.0) - cpu_before_s.get(process.pid, 0.0)) / elapsed_s
                        for process in group]
                 for name, group in processes.items()}
        time.sleep(CPU_SAMPLE_PERIOD_S)
    return share


