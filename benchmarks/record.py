"""Benchmark of the installed `record`: a real flight's 1 kHz IMU and ~390 Hz TDOA in, what it costs.

    source env.sh && python benchmarks/record.py [--duration-s 20] [--json out/benchmarks/record.json]

Two processes, DDS on loopback in a private domain: this one publishes a UTIL flight's IMU
(1 kHz) and TDOA (~390 Hz, TDoA2) in real time, each stamped with the wall clock just before
it is published; the installed `record` (`--qos auto`) writes them into a bag. With two or
more cores the recorder gets a core of its own (sched_setaffinity). One run per publisher QoS:
`sensor` (best effort, as lps_driver_node publishes) and `reliable` (as `play` publishes).

Per run it prints and writes: messages dropped (published minus recorded, per topic), CPU of
the recorder process and of its main (executor) thread as shares of one core after a warm-up,
RSS after the warm-up and at the end, the lag of each message's log time (receipt) behind its
publication (p50/p99/max), the time from SIGINT to exit, and the bag's size; and checks that
rosbags reads back as many messages as the recorder reported.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import re
import shutil
import signal
import sys
import time

import numpy as np
from eskf_live import percentiles_ms, publish
from measured_process import SteadySampler, own_core, pin, write_document
from rosbags.highlevel import AnyReader

from uwb_bag.reader import UTIL_LAYOUT, read_flight
from uwb_bag.typestore import project_typestore
from uwb_common.core.ros_environment import enforce_loopback_environment
from uwb_common.processes import NodeProcess

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
FLIGHT = "0426-traj2.bag"
WARM_UP_S = 2.0
TARGETS = {"dropped_max": 0, "process_cpu_share_max": 0.30, "stop_s_max": 2.0}


def read_back(bag: pathlib.Path) -> tuple[dict[str, int], np.ndarray]:
    """Messages per topic and every message's log time minus its header stamp (s)."""
    counts: dict[str, int] = {}
    lags = []
    with AnyReader([bag], default_typestore=project_typestore()) as reader:
        for connection, log_time_ns, raw in reader.messages():
            stamp = reader.deserialize(raw, connection.msgtype).header.stamp
            lags.append(log_time_ns * 1e-9 - (stamp.sec + stamp.nanosec * 1e-9))
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
    return counts, np.array(lags)


def run(name: str, imu: np.ndarray, tdoa: np.ndarray, duration_s: float, reliable: bool, work_dir: pathlib.Path,
        recorder_cores, other_cores) -> dict:
    bag = work_dir / f"{name}_bag"
    shutil.rmtree(bag, ignore_errors=True)
    recorder = NodeProcess("uwb_bag", "record", work_dir / f"{name}.log", arguments=[str(bag), "/imu", "/tdoa"])
    pin(recorder.pid, recorder_cores, other_cores)
    sampler = SteadySampler(recorder.pid, WARM_UP_S)
    published = publish(imu, tdoa, duration_s, sampler.at_second, reliable=reliable)
    sampler.finish()
    time.sleep(0.5)  # the last messages reach the bag
    signalled_s = time.monotonic()
    recorder.send_signal(signal.SIGINT)
    returncode = recorder.wait(timeout_s=30)
    stop_s = time.monotonic() - signalled_s
    recorder.stop()
    output = recorder.output()
    match = re.search(r"record: (\d+) messages in .*\(/imu (\d+), /tdoa (\d+)\); stopped by SIGINT", output)
    if returncode != 0 or match is None:
        raise RuntimeError(f"record exited {returncode}; its output:\n{output}")
    recorded = {"imu": int(match.group(2)), "tdoa": int(match.group(3))}
    read_counts, lags_s = read_back(bag)
    return {
        "publisher_qos": "reliable" if reliable else "sensor (best effort)",
        "published": published,
        "recorded": recorded,
        "dropped": {topic: published[topic] - recorded[topic] for topic in recorded},
        "bag_read_back_matches": read_counts == {f"/{topic}": count for topic, count in recorded.items()},
        "log_time_lag_ms": percentiles_ms(lags_s),
        **sampler.figures(main_thread="main_thread"),
        "stop_s": stop_s,
        "bag_mib": sum(path.stat().st_size for path in bag.iterdir()) / 2 ** 20,
        "recorder_cores": sorted(recorder_cores or []),
    }


def verdict(figures: dict) -> dict[str, bool]:
    return {
        "dropped": sum(figures["dropped"].values()) <= TARGETS["dropped_max"],
        "process_cpu": figures["process_cpu_share"] <= TARGETS["process_cpu_share_max"],
        "stop": figures["stop_s"] <= TARGETS["stop_s_max"],
        "bag_read_back": figures["bag_read_back_matches"],
    }


def summary_line(name: str, figures: dict) -> str:
    lag = figures["log_time_lag_ms"]
    return (f"{name}: recorded IMU {figures['recorded']['imu']}/{figures['published']['imu']}, TDOA "
            f"{figures['recorded']['tdoa']}/{figures['published']['tdoa']} (dropped {figures['dropped']}); "
            f"CPU process {figures['process_cpu_share']:.1%}, main thread {figures['main_thread_cpu_share']:.1%} "
            f"of a core; RSS {figures['rss_mib_after_warm_up']:.1f} -> {figures['rss_mib_at_end']:.1f} MiB; "
            f"log time after publication p50 {lag['p50']:.2f} ms, p99 {lag['p99']:.2f} ms, max {lag['max']:.2f} ms; "
            f"stopped {figures['stop_s']:.2f} s after SIGINT; bag {figures['bag_mib']:.1f} MiB, read back "
            f"{'whole' if figures['bag_read_back_matches'] else 'DIFFERENT'}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data-dir", type=pathlib.Path, default=REPO_ROOT.parent / "shared" / "data" / "util")
    parser.add_argument("--duration-s", type=float, default=20.0, help="length of each run (s)")
    parser.add_argument("--json", type=pathlib.Path, default=REPO_ROOT / "out" / "benchmarks" / "record.json")
    arguments = parser.parse_args(argv)
    enforce_loopback_environment()
    flight = read_flight([arguments.data_dir / FLIGHT], UTIL_LAYOUT)
    recorder_cores, other_cores = own_core()
    work_dir = REPO_ROOT / "out" / "benchmarks" / "record"
    work_dir.mkdir(parents=True, exist_ok=True)
    load_before = os.getloadavg()
    results = {}
    for name, reliable in (("sensor_qos", False), ("reliable_qos", True)):
        figures = run(name, flight.imu, flight.tdoa, arguments.duration_s, reliable, work_dir, recorder_cores,
                      other_cores)
        figures["meets_target"] = verdict(figures)
        results[name] = figures
        print(summary_line(name, figures), flush=True)
    head = {"flight": FLIGHT, "imu_rate_hz": round(len(flight.imu) / (flight.imu[-1, 0] - flight.imu[0, 0]), 1),
            "tdoa_rate_hz": round(len(flight.tdoa) / (flight.tdoa[-1, 0] - flight.tdoa[0, 0]), 1)}
    document, met = write_document(arguments.json, head, results, TARGETS, load_before)
    print(f"IMU {document['imu_rate_hz']} Hz, TDOA {document['tdoa_rate_hz']} Hz; load average before {load_before}, "
          f"after {document['load_average_after']}; targets met: {met}; written {arguments.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
