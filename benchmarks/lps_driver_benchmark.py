"""LPS driver benchmark: frame parsing and TDOA-engine throughput, node CPU at a real packet rate.

    source env.sh && python benchmarks/lps_driver_benchmark.py [--output out/benchmarks/lps_driver.json]

Figures (targets from issue 5):
- frame reader alone, and reader + decoder + clock mapping + TDOA engine (the whole
  per-byte path of the node), in frames/s for TDoA2 and TDoA3 streams: target ≥ 20,000
  frames/s (a real system produces about 400 frames/s);
- CPU of the installed lps_driver_node (its process, user + system) while lps_emulator
  feeds it a real-time TDoA2 stream (8 anchors, 476 frames/s) and TDoA3 stream (400 frames/s)
  through a pseudo-terminal, with a subscriber on `tdoa` in this process.
The machine may be shared: the load average before and after is recorded with the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import subprocess
import tempfile
import time

from lps_driver.core.frames import FrameReader
from lps_driver.core.sniffer_pipeline import SnifferPipeline
from lps_driver.emulator.radio import CircleTrajectory, RadioScenario, RadioWorld, positions_by_id
from uwb_common.core.anchors import load_anchors
from uwb_common.core.ros_environment import enforce_loopback_environment

ROOT = pathlib.Path(__file__).resolve().parents[1]
ANCHORS = ROOT / "config" / "anchors" / "util_0426.yaml"
READ_CHUNK_BYTES = 512  # what a USB CDC read typically returns under load


def recorded_stream(protocol: str, duration_s: float) -> tuple[bytes, list[float]]:
    """The sniffer's byte stream for `duration_s` of the UTIL constellation, and each frame's arrival time."""
    trajectory = CircleTrajectory((0.3, -0.2, 1.2), 1.0, 0.5)
    world = RadioWorld(RadioScenario(positions_by_id(load_anchors(ANCHORS)), trajectory, protocol=protocol))
    receptions = list(world.receptions(duration_s))
    return b"".join(r.sniffer_frame() for r in receptions), [r.time_s for r in receptions]


def chunks(stream: bytes) -> list[bytes]:
    return [stream[k:k + READ_CHUNK_BYTES] for k in range(0, len(stream), READ_CHUNK_BYTES)]


def best_rate(run, frames: int, repeats: int) -> float:
    """Frames per second of the fastest of `repeats` runs (the least disturbed by other load)."""
    best_s = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        best_s = min(best_s, time.perf_counter() - start)
    return frames / best_s


def throughput(protocol: str, duration_s: float = 30.0, repeats: int = 3) -> dict:
    stream, arrivals = recorded_stream(protocol, duration_s)
    pieces = chunks(stream)
    frames = len(arrivals)
    # One host time per chunk: the time the chunk's last frame arrived.
    chunk_times = [1.8e9 + arrivals[min(frames - 1, (k + 1) * frames * READ_CHUNK_BYTES // len(stream))]
                   for k in range(len(pieces))]

    def read_frames() -> None:
        reader = FrameReader()
        for piece in pieces:
            reader.feed(piece)

    measurements = []

    def full_pipeline() -> None:
        pipeline = SnifferPipeline()
        measurements.clear()
        for piece, host_time_s in zip(pieces, chunk_times, strict=True):
            measurements.extend(pipeline.feed(piece, host_time_s))

    return {
        "frames": frames,
        "frame_reader_frames_per_s": round(best_rate(read_frames, frames, repeats)),
        "reader_decoder_engine_frames_per_s": round(best_rate(full_pipeline, frames, repeats)),
        "tdoa_per_frame": round(len(measurements) / frames, 3),
    }


def node_cpu(protocol: str, warm_up_s: float = 4.0, measure_s: float = 15.0) -> dict:
    from rclpy.qos import qos_profile_sensor_data  # rclpy only after the loopback environment is set

    from uwb_common.processes import cpu_seconds, executable_path
    from uwb_common.testing.probe import RosProbe
    from uwb_tdoa_msgs.msg import Tdoa

    with tempfile.TemporaryDirectory() as folder:
        link = pathlib.Path(folder) / "ttyLPS"
        emulator = subprocess.Popen(
            [str(executable_path("lps_driver", "lps_emulator")), "--link", str(link), "--anchors", str(ANCHORS),
             "--protocol", protocol, "--speed-m-s", "0.5"], stdout=subprocess.PIPE, text=True)
        assert emulator.stdout.readline().startswith("ready")
        node = subprocess.Popen(
            [str(executable_path("lps_driver", "lps_driver_node")), "--ros-args", "--params-file",
             str(ROOT / "config" / "lps_driver.yaml"), "-p", f"port:={link}", "-p", "imu_source:=none"],
            stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
        probe = RosProbe()
        received = []
        probe.node.create_subscription(Tdoa, "tdoa", received.append, qos_profile_sensor_data)
        try:
            probe.spin_for(warm_up_s)
            node_start, emulator_start, count_start = cpu_seconds(node.pid), cpu_seconds(emulator.pid), len(received)
            wall_start = time.monotonic()
            probe.spin_for(measure_s)
            wall_s = time.monotonic() - wall_start
            node_cpu_s, emulator_cpu_s = cpu_seconds(node.pid) - node_start, cpu_seconds(emulator.pid) - emulator_start
            tdoa_rate_hz = (len(received) - count_start) / wall_s
        finally:
            probe.close()
            for process in (node, emulator):
                process.terminate()
                process.wait(timeout=10)
    return {
        "tdoa_received_per_s": round(tdoa_rate_hz, 1),
        "node_cpu_percent_of_one_core": round(100 * node_cpu_s / wall_s, 1),
        "emulator_cpu_percent_of_one_core": round(100 * emulator_cpu_s / wall_s, 1),
        "measured_s": round(wall_s, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--output", type=pathlib.Path, default=ROOT / "out" / "benchmarks" / "lps_driver.json")
    parser.add_argument("--skip-node", action="store_true", help="only the in-process throughput figures")
    arguments = parser.parse_args()
    enforce_loopback_environment()
    report = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                          "load_average_before": os.getloadavg()}}
    report["throughput"] = {protocol: throughput(protocol) for protocol in ("tdoa2", "tdoa3")}
    for protocol, figures in report["throughput"].items():
        print(f"{protocol}: frame reader {figures['frame_reader_frames_per_s']:,} frames/s; reader + decoder + "
              f"engine {figures['reader_decoder_engine_frames_per_s']:,} frames/s (target ≥ 20,000)")
    if not arguments.skip_node:
        report["node"] = {protocol: node_cpu(protocol) for protocol in ("tdoa2", "tdoa3")}
        for protocol, figures in report["node"].items():
            print(f"{protocol}: lps_driver_node {figures['node_cpu_percent_of_one_core']} % of one core at "
                  f"{figures['tdoa_received_per_s']} TDOA/s (emulator {figures['emulator_cpu_percent_of_one_core']} %)")
    report["machine"]["load_average_after"] = os.getloadavg()
    print(f"load average before {report['machine']['load_average_before']}, after "
          f"{report['machine']['load_average_after']} on {report['machine']['cpus']} CPUs")
    arguments.output.parent.mkdir(parents=True, exist_ok=True)
    arguments.output.write_text(json.dumps(report, indent=2) + "\n")
    print(f"written to {arguments.output}")


if __name__ == "__main__":
    main()
