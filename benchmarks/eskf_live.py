"""Benchmark of the live eskf_node: a real flight in at its sensor rates, odometry out at 420 Hz.

    source env.sh && python benchmarks/eskf_live.py [--soak-s 600] [--json out/benchmarks/eskf_live.json]

Three processes, DDS on loopback in a private domain: this one publishes a UTIL flight's IMU
(1 kHz, then decimated to 420 Hz) and TDOA (~390 Hz, TDoA2) in real time, each stamped with
the wall clock just before it is published, as lps_driver_node stamps them; the installed
eskf_node; and a receiver process that records each odometry's receipt. With two or more
cores the node gets a core of its own (sched_setaffinity) and the other two share the rest;
`--share-cores` lets every process run on every core (the node's DDS threads then need not
wait for its executor). `--runs` picks some of the runs below. `--baseline WORKSPACE` runs
another checkout's installed eskf_node through each run too, right after this one's, and
prints the ratio of their CPU (`workspaces.py`).

Per run it prints and writes: output rate and largest gap, IMU/TDOA dropped (published minus
what the node counted), odometry lost (the node's count minus the receipts), latency from
the IMU sample's publication to the odometry's publication (the node's own diagnostics) and
to its receipt in the receiver (p50/p99/max), CPU of the node process and of its executor
(main) thread as shares of one core, and RSS after warm-up and at the end. The 1 kHz run
loops the flight for `--soak-s` seconds (stamps keep increasing) to show that memory stays flat.

Two more 1 kHz runs, over `--duration-s`:
- `tdoa_late`: every TDOA published 0–1 s after its stamp (a random delay, the stream's order
  kept: a driver served late), best effort as the driver publishes and as the on-time runs:
  the latency of the odometry, and the node's innovations against those of the same stamped
  streams replayed in stamp order (`live = replay`, m; a message dropped would show there);
- `busy`, with reliable inputs (a node stopped for seconds would lose best-effort input):
  `--busy` processes keep the cores busy beside the node (no core of its own), and
  half-way the node is stopped for `--stall-s` (SIGSTOP: a CPU hiccup), so that it falls behind
  real time: the odometry's lag behind it, the periods whose `/diagnostics` said "behind real
  time: outputs thinned", and whether that ended once the node caught up.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing
import os
import pathlib
import signal
import sys
import threading
import time

import numpy as np
from measured_process import SteadySampler, own_core, pin, write_document
from workspaces import Workspace

from uwb_bag.reader import UTIL_LAYOUT, read_flight
from uwb_common.core.ros_environment import enforce_loopback_environment
from uwb_common.processes import BusyProcesses, NodeProcess, write_params_file

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
FLIGHT = "0426-traj2.bag"
PUBLISH_RATE_HZ = 420.0
WARM_UP_S = 5.0
RELIABLE_PUBLISHER_DEPTH = 10_000  # 10 s of the 1 kHz IMU
TARGETS = {"output_rate_hz_min": 419.0, "largest_gap_ms_max": 6.0, "imu_dropped_share_max": 0.001,
           "tdoa_dropped_max": 0, "odometry_lost_max": 0, "latency_p50_ms_max": 0.5, "latency_p99_ms_max": 1.0,
           "process_cpu_share_max": 0.30, "executor_cpu_share_max": 0.22, "live_minus_replay_m_max": 0.001}


# ----------------------------------------------------------------------------- receiver
def receive(results_path: str, ready, stop, cores) -> None:
    """Child process: record (stamp, receipt time) of every odometry, the node's last report on
    each part and every report on its output (each holds one period's latencies)."""
    if cores:
        os.sched_setaffinity(0, cores)
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from uwb_tdoa_msgs.msg import TdoaInnovation

    rclpy.init()
    node = rclpy.create_node("benchmark_receiver")
    stamps, receipts, diagnostics, output_reports, innovations = [], [], {}, [], []

    def on_odometry(message) -> None:
        receipts.append(time.time())
        stamps.append(message.header.stamp.sec + message.header.stamp.nanosec * 1e-9)

    def on_diagnostics(array) -> None:
        for status in array.status:
            diagnostics[status.name] = {value.key: value.value for value in status.values}
            if status.name.endswith(": output"):
                output_reports.append({**diagnostics[status.name], "message": status.message})

    def on_innovation(message) -> None:
        innovations.append((message.header.stamp.sec, message.header.stamp.nanosec, message.anchor_a,
                            message.anchor_b, message.innovation))

    node.create_subscription(Odometry, "/odometry", on_odometry,
                             QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 10)
    node.create_subscription(TdoaInnovation, "/innovations", on_innovation,
                             QoSProfile(depth=10_000, reliability=ReliabilityPolicy.RELIABLE))
    ready.set()
    while not stop.is_set():
        rclpy.spin_once(node, timeout_sec=0.05)
    end = time.monotonic() + 2.0  # the node's last diagnostics after the data ended
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    np.savez(results_path, stamps=np.array(stamps), receipts=np.array(receipts),
             innovations=np.array(innovations, dtype=float).reshape(-1, 5))
    pathlib.Path(results_path + ".json").write_text(json.dumps({"last": diagnostics, "output": output_reports}))
    node.destroy_node()
    rclpy.shutdown()


# ---------------------------------------------------------------------------- the flight
def decimated(imu: np.ndarray, rate_hz: float) -> np.ndarray:
    """The IMU rows nearest a grid at `rate_hz` (each row at most once)."""
    grid = np.arange(imu[0, 0], imu[-1, 0], 1.0 / rate_hz)
    return imu[np.unique(np.clip(np.searchsorted(imu[:, 0], grid), 0, len(imu) - 1))]


def schedule(imu: np.ndarray, tdoa: np.ndarray, duration_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(offset s, kind 0 IMU / 1 TDOA, row) of every message for `duration_s`, looping the flight."""
    lap_s = max(imu[-1, 0], tdoa[-1, 0]) - imu[0, 0] + 1.0 / 1000
    offsets, kinds, rows = [], [], []
    for lap in range(int(np.ceil(duration_s / lap_s))):
        for kind, data in ((0, imu), (1, tdoa)):
            offsets.append(data[:, 0] - imu[0, 0] + lap * lap_s)
            kinds.append(np.full(len(data), kind))
            rows.append(np.arange(len(data)))
    offsets, kinds, rows = (np.concatenate(values) for values in (offsets, kinds, rows))
    order = np.argsort(offsets, kind="stable")
    keep = offsets[order] < duration_s
    return offsets[order][keep], kinds[order][keep], rows[order][keep]


def late_delivery_s(stamps_s: np.ndarray, max_delay_s: float, seed: int = 0) -> np.ndarray:
    """Publication offsets of a stream delivered a random 0–`max_delay_s` after its stamps, in
    its own order (a driver served late delivers its backlog in order)."""
    return np.maximum.accumulate(stamps_s + np.random.default_rng(seed).uniform(0.0, max_delay_s, len(stamps_s)))


def publish(imu: np.ndarray, tdoa: np.ndarray, duration_s: float, on_second=None, reliable: bool = False,
            tdoa_max_delay_s: float = 0.0) -> dict:
    """Publish the flight on /imu and /tdoa in real time, stamped at publication (best effort, as
    a driver does, or reliable); each TDOA published a random 0–`tdoa_max_delay_s` after its
    stamp. Returns the counts and, per topic, every message's stamp (sec, nanosec) and row."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu

    from uwb_common.ros.stamps import to_stamp
    from uwb_tdoa_msgs.msg import Tdoa

    rclpy.init()
    node = rclpy.create_node("benchmark_publisher")
    # Reliable, the writer keeps what the node has not acknowledged: 1,000 deep, a 1.5 s stall at
    # 1 kHz overwrote 150-171 IMU samples before the node could take them.
    qos = QoSProfile(depth=RELIABLE_PUBLISHER_DEPTH if reliable else 100,
                     reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT)
    imu_publisher, tdoa_publisher = node.create_publisher(Imu, "/imu", qos), node.create_publisher(Tdoa, "/tdoa", qos)
    while imu_publisher.get_subscription_count() == 0 or tdoa_publisher.get_subscription_count() == 0:
        time.sleep(0.05)
    imu_message, tdoa_message = Imu(), Tdoa()
    imu_message.header.frame_id, tdoa_message.header.frame_id = "imu_link", "uwb_tag"
    stamp_offsets, kinds, rows = schedule(imu, tdoa, duration_s)
    publish_offsets = stamp_offsets.copy()
    if tdoa_max_delay_s > 0:
        is_tdoa = kinds == 1
        publish_offsets[is_tdoa] = late_delivery_s(stamp_offsets[is_tdoa], tdoa_max_delay_s)
    order = np.argsort(publish_offsets, kind="stable")
    imu_rows, tdoa_rows = imu.tolist(), tdoa.tolist()
    sent = {0: [], 1: []}  # kind -> (sec, nanosec, row)
    start_s, start_wall_s, next_second = time.monotonic(), time.time(), 1.0
    for offset_s, stamp_offset_s, kind, row in zip(publish_offsets[order].tolist(), stamp_offsets[order].tolist(),
                                                   kinds[order].tolist(), rows[order].tolist(), strict=True):
        delay_s = start_s + offset_s - time.monotonic()
        if delay_s > 0:
            time.sleep(delay_s)
        # Stamped at publication, as a driver does; a late TDOA with the time it was due.
        stamp = to_stamp(time.time() if offset_s == stamp_offset_s else start_wall_s + stamp_offset_s)
        if kind == 0:
            _, ax, ay, az, wx, wy, wz = imu_rows[row]
            acceleration, rate = imu_message.linear_acceleration, imu_message.angular_velocity
            acceleration.x, acceleration.y, acceleration.z, rate.x, rate.y, rate.z = ax, ay, az, wx, wy, wz
            imu_message.header.stamp = stamp
            imu_publisher.publish(imu_message)
        else:
            _, anchor_a, anchor_b, distance_diff, _ = tdoa_rows[row]
            tdoa_message.anchor_a, tdoa_message.anchor_b = int(anchor_a), int(anchor_b)
            tdoa_message.distance_diff = distance_diff
            tdoa_message.header.stamp = stamp
            tdoa_publisher.publish(tdoa_message)
        sent[kind].append((stamp.sec, stamp.nanosec, row))
        if on_second is not None and offset_s >= next_second:
            on_second(offset_s)
            next_second += 1.0
    if reliable:  # what is still unacknowledged when the publisher goes would not count as dropped
        for publisher in (imu_publisher, tdoa_publisher):
            publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=2.0))
    node.destroy_node()
    rclpy.shutdown()
    return {"imu": int(np.sum(kinds == 0)), "tdoa": int(np.sum(kinds == 1)), "duration_s": duration_s,
            "sent_imu": sent[0], "sent_tdoa": sent[1]}


# ------------------------------------------------------------------------ measurements
def percentiles_ms(values_s: np.ndarray) -> dict:
    if values_s.size == 0:
        return {"p50": None, "p99": None, "max": None}
    p50, p99 = np.percentile(values_s, [50, 99])
    return {"p50": 1e3 * float(p50), "p99": 1e3 * float(p99), "max": 1e3 * float(values_s.max())}


def node_latency_ms(output_reports: list[dict]) -> dict:
    """The node's IMU-stamp-to-publication latency over its 1 s periods after the warm-up: the
    median of their p50s, the largest maximum, and the shares of outputs later than 1 and 3 ms
    (p99 ≤ 1 ms exactly when at most 1% are later than 1 ms)."""
    after_warm_up = output_reports[int(WARM_UP_S):]
    periods = [report for report in after_warm_up[1:] if "IMU stamp to published p50 (ms)" in report]
    if not periods:
        return {"p50": None, "max": None, "share_later_than_1ms": None, "share_later_than_3ms": None, "periods": 0}
    published = int(periods[-1]["published"]) - int(after_warm_up[0]["published"])

    def share_later_than(milliseconds: int) -> float:
        key = f"published more than {milliseconds} ms after the IMU stamp"
        return sum(int(report[key]) for report in periods) / max(published, 1)

    return {"p50": float(np.median([float(report["IMU stamp to published p50 (ms)"]) for report in periods])),
            "max": max(float(report["IMU stamp to published max (ms)"]) for report in periods),
            "share_later_than_1ms": share_later_than(1), "share_later_than_3ms": share_later_than(3),
            "periods": len(periods)}


def replay_innovations(imu: np.ndarray, tdoa: np.ndarray, published: dict, node_parameters: dict) -> np.ndarray:
    """The updates of the published streams, as stamped, replayed in stamp order with the node's
    configuration: rows (stamp sec, nanosec as the node's innovations carry it, anchor a, anchor b,
    innovation m)."""
    from uwb_common.core.anchors import load_anchors
    from uwb_common.ros.stamps import to_stamp
    from uwb_eskf.core.estimator import UwbImuEstimator
    from uwb_eskf.core.measurements import ImuSample, TdoaMeasurement
    from uwb_eskf.core.runner import MeasurementRunner
    from uwb_eskf.offline import load_config

    config = dataclasses.replace(load_config(REPO_ROOT / "config" / "eskf.yaml"),
                                 history_length_s=node_parameters["history_length_s"])
    measurements = [ImuSample(sec + nanosec * 1e-9, tuple(imu[row, 1:4].tolist()), tuple(imu[row, 4:7].tolist()))
                    for sec, nanosec, row in published["sent_imu"]]
    measurements += [TdoaMeasurement(sec + nanosec * 1e-9, int(tdoa[row, 1]), int(tdoa[row, 2]), float(tdoa[row, 3]))
                     for sec, nanosec, row in published["sent_tdoa"]]
    measurements.sort(key=lambda m: (m.time_s, type(m) is not ImuSample))  # stamp order, IMU first at equal stamps
    runner = MeasurementRunner(UwbImuEstimator(config, load_anchors(node_parameters["anchors_file"])), PUBLISH_RATE_HZ)
    rows = []
    for innovation in (innovation for step in runner.run(measurements) for innovation in step.innovations):
        stamp = to_stamp(innovation.time_s)
        rows.append((stamp.sec, stamp.nanosec, innovation.anchor_a, innovation.anchor_b, innovation.innovation_m))
    return np.array(rows, dtype=float).reshape(-1, 5)


def innovation_difference_m(live: np.ndarray, replayed: np.ndarray) -> dict:
    """The node's innovations against the replay's, matched by (stamp, pair)."""
    replayed_by_key = {(int(sec), int(nanosec), int(a), int(b)): value
                       for sec, nanosec, a, b, value in replayed.tolist()}
    differences, unmatched = [], 0
    for sec, nanosec, a, b, value in live.tolist():
        twin = replayed_by_key.get((int(sec), int(nanosec), int(a), int(b)))
        if twin is None:
            unmatched += 1
        else:
            differences.append(abs(value - twin))
    return {"live": len(live), "replayed": len(replayed), "unmatched": unmatched,
            "max_m": float(max(differences)) if differences else None}


def behind_periods(output_reports: list[dict]) -> dict:
    """Which of the node's output reports said it was behind real time, and whether that ended."""
    behind = [index for index, report in enumerate(output_reports) if "behind real time" in report["message"]]
    return {"reports": len(output_reports), "behind": len(behind),
            "thinned": int(output_reports[-1].get("thinned", 0)) if output_reports else 0,
            "cleared": bool(behind) and behind[-1] < len(output_reports) - 1,
            "messages": sorted({output_reports[index]["message"] for index in behind})[:3]}


def run(name: str, imu: np.ndarray, tdoa: np.ndarray, duration_s: float, work_dir: pathlib.Path,
        node_cores, other_cores, tdoa_max_delay_s: float = 0.0, busy: int = 0, stall_s: float = 0.0,
        workspace: Workspace | None = None) -> dict:
    # Reliable costs the node's DDS acknowledgements: until 2026-12-21 the late-TDOA run was
    # reliable too, and 4-5% of its odometry came later than 1 ms against 1.5-2.9% best effort.
    reliable = bool(busy or stall_s)
    lossless = {"subscription": {"reliability": "reliable", "history": "keep_all"}}
    node_parameters = {
        "anchors_file": str(REPO_ROOT.parent / "shared" / "data" / "util" / "anchors_0426.yaml"),
        "publish_rate_hz": PUBLISH_RATE_HZ, "expected_imu_rate_hz": 400.0, "diagnostics_period_s": 1.0,
        # A delay of up to 1 s, plus its delivery, within the history.
        "history_length_s": 1.5 if tdoa_max_delay_s else 1.0,
        **({"qos_overrides": {"/imu": lossless, "/tdoa": lossless}} if reliable else {})}
    config = REPO_ROOT / "config" / "eskf.yaml"
    if workspace is not None:  # what it knows of them: a baseline refuses a parameter newer than itself
        node_parameters = workspace.known_parameters(config, "eskf_node", node_parameters)
    params = write_params_file(work_dir / f"{name}.params.yaml", node_parameters)
    if workspace is None:
        node = NodeProcess("uwb_eskf", "eskf_node", work_dir / f"{name}.log", params_files=[config, params])
    else:
        node = NodeProcess("uwb_eskf", "eskf_node", work_dir / f"{name}.baseline.log",
                           params_files=[workspace.config(config), params],
                           installed_at=workspace.executable("uwb_eskf", "eskf_node"),
                           environment=workspace.environment())
    pid = node.pid
    if not busy:
        pin(pid, node_cores, other_cores)
    context = multiprocessing.get_context("spawn")
    ready, stop = context.Event(), context.Event()
    results_path = str(work_dir / f"{name}_received")
    receiver = context.Process(target=receive, args=(results_path, ready, stop, None if busy else other_cores))
    receiver.start()
    ready.wait(30)
    samples, sampler = {}, SteadySampler(pid, WARM_UP_S)

    def on_second(offset_s: float) -> None:
        sampler.at_second(offset_s)
        if stall_s and "stalled" not in samples and offset_s >= duration_s / 2:
            samples["stalled"] = offset_s  # a CPU hiccup: the node gets none for stall_s, its inputs queue
            os.killpg(pid, signal.SIGSTOP)
            threading.Timer(stall_s, os.killpg, (pid, signal.SIGCONT)).start()

    with BusyProcesses(busy):
        published = publish(imu, tdoa, duration_s, on_second, reliable=reliable, tdoa_max_delay_s=tdoa_max_delay_s)
        sampler.finish()
        time.sleep(2.0 if busy or stall_s else 0.0)  # a node behind real time to catch up, and say so
    stop.set()
    receiver.join(30)
    node.stop()
    received = np.load(results_path + ".npz")
    diagnostics = json.loads(pathlib.Path(results_path + ".json").read_text())
    node_counts = {part: diagnostics["last"].get(f"/eskf_node: {part}", {}) for part in ("imu", "tdoa", "output")}
    stamps, receipts = received["stamps"], received["receipts"]
    steady = stamps >= stamps[0] + WARM_UP_S if stamps.size else stamps
    gaps_s = np.diff(stamps[steady])
    node_published = int(node_counts["output"].get("published", 0))
    figures = {
        "imu_rate_hz": round(len(imu) / (imu[-1, 0] - imu[0, 0]), 1),
        "published": {key: published[key] for key in ("imu", "tdoa", "duration_s")},
        "output_rate_hz": float((steady.sum() - 1) / (stamps[steady][-1] - stamps[steady][0])),
        "largest_gap_ms": 1e3 * float(gaps_s.max()),
        "imu_dropped": published["imu"] - int(node_counts["imu"].get("samples", 0)),
        "tdoa_dropped": published["tdoa"] - int(node_counts["tdoa"].get("measurements", 0)),
        "tdoa_stale": int(node_counts["tdoa"].get("stale", 0)),
        "odometry_published": node_published,
        "odometry_lost": node_published - len(stamps),
        "latency_publication_to_publication_ms": node_latency_ms(diagnostics["output"]),
        "latency_publication_to_receipt_ms": percentiles_ms(receipts[steady] - stamps[steady]),
        **sampler.figures(main_thread="executor"),
        "node_cores": sorted(node_cores or []) if not busy else [],
        "tdoa_max_delay_s": tdoa_max_delay_s, "busy_processes": busy, "stall_s": stall_s,
        "behind_real_time": behind_periods(diagnostics["output"]),
    }
    if tdoa_max_delay_s:
        figures["innovations_live_minus_replay"] = innovation_difference_m(
            received["innovations"], replay_innovations(imu, tdoa, published, node_parameters))
    return figures


def verdict(figures: dict) -> dict[str, bool]:
    """The targets a run meets. A run with a stall is meant to fall behind: its targets are that
    the node says so and stops saying so once it has caught up."""
    if figures["stall_s"]:
        behind = figures["behind_real_time"]
        return {"behind_said": behind["behind"] > 0, "behind_cleared": behind["cleared"]}
    imu_share = figures["imu_dropped"] / figures["published"]["imu"]
    met = {
        "output_rate_hz": figures["output_rate_hz"] >= TARGETS["output_rate_hz_min"],
        "largest_gap_ms": figures["largest_gap_ms"] <= TARGETS["largest_gap_ms_max"],
        "imu_dropped": imu_share <= TARGETS["imu_dropped_share_max"],
        "tdoa_dropped": figures["tdoa_dropped"] <= TARGETS["tdoa_dropped_max"],
        "odometry_lost": figures["odometry_lost"] <= TARGETS["odometry_lost_max"],
        "latency_p50": figures["latency_publication_to_publication_ms"]["p50"] <= TARGETS["latency_p50_ms_max"],
        "latency_p99": figures["latency_publication_to_publication_ms"]["share_later_than_1ms"] <= 0.01,
        "process_cpu": figures["process_cpu_share"] <= TARGETS["process_cpu_share_max"],
        "executor_cpu": figures["executor_cpu_share"] <= TARGETS["executor_cpu_share_max"],
    }
    if figures["tdoa_max_delay_s"]:
        difference = figures["innovations_live_minus_replay"]
        met["live_equals_replay"] = (difference["max_m"] is not None and difference["unmatched"] == 0
                                     and difference["max_m"] <= TARGETS["live_minus_replay_m_max"])
    return met


def summary_line(name: str, figures: dict) -> str:
    node_latency = figures["latency_publication_to_publication_ms"]
    receipt = figures["latency_publication_to_receipt_ms"]
    return (f"{name}: output {figures['output_rate_hz']:.1f} Hz (largest gap {figures['largest_gap_ms']:.2f} ms), "
            f"dropped IMU {figures['imu_dropped']}/{figures['published']['imu']}, TDOA {figures['tdoa_dropped']}/"
            f"{figures['published']['tdoa']}, odometry lost {figures['odometry_lost']}; latency to publication "
            f"p50 {node_latency['p50']:.2f} ms, max {node_latency['max']:.2f} ms, later than 1 ms "
            f"{node_latency['share_later_than_1ms']:.2%}, than 3 ms {node_latency['share_later_than_3ms']:.2%}; "
            f"to receipt {receipt['p50']:.2f}/{receipt['p99']:.2f}/{receipt['max']:.2f} ms; CPU process "
            f"{figures['process_cpu_share']:.0%}, executor thread {figures['executor_cpu_share']:.0%}; RSS "
            f"{figures['rss_mib_after_warm_up']:.1f} -> {figures['rss_mib_at_end']:.1f} MiB over "
            f"{figures['measured_over_s']:.0f} s" + _conditions_line(figures))


def _conditions_line(figures: dict) -> str:
    """What the late-TDOA and busy runs add to the line."""
    parts = []
    if figures["tdoa_max_delay_s"]:
        difference = figures["innovations_live_minus_replay"]
        largest = "-" if difference["max_m"] is None else f"{1e3 * difference['max_m']:.6f} mm"
        parts.append(f"TDOA 0-{figures['tdoa_max_delay_s']:g} s late: {figures['tdoa_stale']} stale, "
                     f"innovations live - replay {largest} max over {difference['live'] - difference['unmatched']}"
                     f"/{difference['replayed']} matched")
    if figures["busy_processes"] or figures["stall_s"]:
        behind = figures["behind_real_time"]
        parts.append(f"{figures['busy_processes']} busy processes, a {figures['stall_s']:g} s stall: behind real "
                     f"time in {behind['behind']}/{behind['reports']} diagnostics periods ({behind['thinned']} "
                     f"outputs thinned), {'cleared once caught up' if behind['cleared'] else 'NOT cleared'}")
    return "".join(f"; {part}" for part in parts)


RUNS = ("imu_1khz", "imu_420hz", "imu_1khz_tdoa_late", "imu_1khz_busy")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data-dir", type=pathlib.Path, default=REPO_ROOT.parent / "shared" / "data" / "util")
    parser.add_argument("--soak-s", type=float, default=600.0, help="length of the 1 kHz run (s)")
    parser.add_argument("--duration-s", type=float, default=60.0,
                        help="length of the 420 Hz, late-TDOA and busy runs (s)")
    parser.add_argument("--busy", type=int, default=2, help="busy processes beside the node in the busy run")
    parser.add_argument("--stall-s", type=float, default=1.5, help="the node stopped this long in the busy run (s)")
    parser.add_argument("--runs", nargs="+", choices=RUNS, default=RUNS, help="which runs (default: all)")
    parser.add_argument("--share-cores", action="store_true",
                        help="every process on every core (default: the node on a core of its own)")
    parser.add_argument("--json", type=pathlib.Path, default=REPO_ROOT / "out" / "benchmarks" / "eskf_live.json")
    parser.add_argument("--baseline", type=pathlib.Path, metavar="WORKSPACE",
                        help="another checkout, set up, whose installed eskf_node runs each run too, right after this "
                             "one's (workspaces.py)")
    arguments = parser.parse_args(argv)
    enforce_loopback_environment()
    baseline = None if arguments.baseline is None else Workspace(arguments.baseline)
    flight = read_flight([arguments.data_dir / FLIGHT], UTIL_LAYOUT)
    node_cores, other_cores = own_core(share=arguments.share_cores)
    work_dir = REPO_ROOT / "out" / "benchmarks" / "eskf_live"
    work_dir.mkdir(parents=True, exist_ok=True)
    load_before = os.getloadavg()
    results = {}
    runs = (("imu_1khz", flight.imu, arguments.soak_s, {}),
            ("imu_420hz", decimated(flight.imu, 420.0), arguments.duration_s, {}),
            ("imu_1khz_tdoa_late", flight.imu, arguments.duration_s, {"tdoa_max_delay_s": 1.0}),
            ("imu_1khz_busy", flight.imu, arguments.duration_s, {"busy": arguments.busy, "stall_s": arguments.stall_s}))
    for name, imu, duration_s, conditions in (run_ for run_ in runs if run_[0] in arguments.runs):
        for workspace in (None,) if baseline is None else (None, baseline):
            label = name if workspace is None else f"{name} (baseline)"
            figures = run(name, imu, flight.tdoa, duration_s, work_dir, node_cores, other_cores, **conditions,
                          workspace=workspace)
            figures["meets_target"] = verdict(figures)
            results[label] = figures
            print(summary_line(label, figures), flush=True)
        if baseline is not None:
            ratio = results[name]["process_cpu_share"] / results[f"{name} (baseline)"]["process_cpu_share"]
            results[name]["process_cpu_share_to_baseline"] = ratio
            print(f"{name}: process CPU {ratio:.2f}× the baseline's", flush=True)
    head = {"flight": FLIGHT, "baseline": None if baseline is None else baseline.described()}
    document, met = write_document(arguments.json, head, results, TARGETS, load_before)
    print(f"load average before {load_before}, after {document['load_average_after']}; targets met: {met}; "
          f"written {arguments.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
