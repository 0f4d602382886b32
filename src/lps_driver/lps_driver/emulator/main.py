"""lps_emulator: play an LPS node in sniffer mode on a pseudo-terminal, in real time.

    lps_emulator --link /tmp/lps0 --anchors config/anchors/util_0426.yaml --protocol tdoa3 --truth truth.jsonl

The driver opens the --link path like a USB port. The truth file (JSON lines) starts with
the scenario (anchors, clock offsets) and has one line per frame delivered complete in
binary mode: host time of reception, anchor, tag position. SIGUSR1 unplugs and replugs
the device at the same path.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time

from lps_driver.emulator.pty_device import PtyDevice
from lps_driver.emulator.radio import CircleTrajectory, RadioScenario, RadioWorld, positions_by_id
from lps_driver.emulator.sniffer_node import SnifferNodeEmulator
from lps_driver.emulator.timeline import paced, reception_record, scenario_record
from uwb_common.core.anchors import load_anchors
from uwb_common.core.arguments import bounded, path_argument, positive_duration
from uwb_common.core.errors import ConfigurationError
from uwb_common.core.exit_codes import EXIT_USAGE
from uwb_common.core.output_files import check_writable
from uwb_common.core.signals import SignalRequest

# Beyond these the scenario is a typo, not a flight: clock errors no crystal has (the DW1000's
# is ±20 ppm; ±1e6 ppm would stop a clock), and distances far past a UWB radio's reach (a tag
# 1e16 m out is heard a year later: the emulator just waits).
MAX_PPM = 1000.0
MAX_DISTANCE_M = 1000.0


def nlos_bias(text: str) -> tuple[int, float]:
    """`ID:METRES` -> (anchor id, extra path in metres, ≥ 0)."""
    anchor, _, metres = text.partition(":")
    try:
        return int(anchor), bounded(0.0, MAX_DISTANCE_M, "m")(metres)
    except (ValueError, argparse.ArgumentTypeError):
        raise argparse.ArgumentTypeError(f"expected ID:METRES such as 3:0.5, got {text!r} "
                                         f"(0 ≤ METRES ≤ {MAX_DISTANCE_M:g})") from None


def probability(text: str) -> float:
    value = float(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"a probability lies in [0, 1], got {value}")
    return value


def parse_arguments(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="lps_emulator", description=__doc__.split("\n\n")[0])
    parser.add_argument("--link", required=True, type=path_argument,
                        help="path the driver opens (a symlink to the pty)")
    parser.add_argument("--anchors", required=True, type=path_argument, help="anchor constellation YAML")
    parser.add_argument("--protocol", choices=("tdoa2", "tdoa3"), default="tdoa2")
    parser.add_argument("--duration-s", type=positive_duration, default=3600.0)  # inf: until interrupted
    parser.add_argument("--truth", type=path_argument, help="write the truth (JSON lines) here")
    distance, ppm = bounded(0.0, MAX_DISTANCE_M, "m"), bounded(-MAX_PPM, MAX_PPM, "ppm")
    parser.add_argument("--radius-m", type=distance, default=1.0, help="radius of the tag's circle")
    parser.add_argument("--speed-m-s", type=bounded(-MAX_DISTANCE_M, MAX_DISTANCE_M, "m/s"), default=0.1,
                        help="tag speed along the circle")
    parser.add_argument("--height-m", type=bounded(-MAX_DISTANCE_M, MAX_DISTANCE_M, "m"), default=1.0,
                        help="tag height")
    parser.add_argument("--anchor-ppm", type=bounded(0.0, MAX_PPM, "ppm"), default=25.0,
                        help="anchor clock offsets drawn from ±this")
    parser.add_argument("--anchor-drift-ppm-per-s", type=bounded(0.0, MAX_PPM, "ppm/s"), default=0.0,
                        help="anchor clock rates change by up to ±this (warming up)")
    parser.add_argument("--sniffer-ppm", type=ppm, default=12.0, help="sniffer clock offset")
    parser.add_argument("--noise-m", type=distance, default=0.0, help="range noise standard deviation")
    parser.add_argument("--nlos", action="append", default=[], type=nlos_bias, metavar="ID:METRES",
                        help="NLOS bias of one anchor")
    parser.add_argument("--packet-loss", type=probability, default=0.0, help="probability the sniffer misses a packet")
    parser.add_argument("--garbage-probability", type=probability, default=0.0, help="garbage bytes before a frame")
    parser.add_argument("--cut-probability", type=probability, default=0.0, help="a frame cut short")
    parser.add_argument("--corrupt-probability", type=probability, default=0.0,
                        help="one random byte of a frame overwritten")
    parser.add_argument("--no-banner", action="store_true", help="no boot text when the port appears")
    parser.add_argument("--seed", type=int, default=0)
    return parser.parse_args(argv)


def build_world(args: argparse.Namespace) -> RadioWorld:
    constellation = load_anchors(args.anchors)
    center = constellation.positions_m.mean(axis=0)
    return RadioWorld(RadioScenario(
        anchor_positions_m=positions_by_id(constellation),
        trajectory=CircleTrajectory((float(center[0]), float(center[1]), args.height_m), args.radius_m,
                                    args.speed_m_s),
        protocol=args.protocol, anchor_clock_ppm_limit=args.anchor_ppm,
        anchor_drift_ppm_per_s_limit=args.anchor_drift_ppm_per_s, sniffer_clock_ppm=args.sniffer_ppm,
        noise_stddev_m=args.noise_m, nlos_bias_m=dict(args.nlos), tag_packet_loss=args.packet_loss, seed=args.seed,
    ))


def run(world: RadioWorld, node: SnifferNodeEmulator, duration_s: float, truth, stop: SignalRequest,
        replug: SignalRequest) -> None:
    """Emit every reception at its time on the host clock, writing the truth."""
    start_s = time.time()
    for reception in paced(world.receptions(duration_s), lambda reception: reception.time_s, start_s, stop):
        if replug.take():
            node.replug()
        if node.emit(reception) and truth is not None:
            truth.write(json.dumps(reception_record(start_s, reception)) + "\n")


def main(argv: list[str] | None = None) -> int:
    args = parse_arguments(argv)
    try:
        for what, path in (("--link", args.link), ("--truth", args.truth)):  # before the port appears
            if path is not None:
                check_writable(path, what)
        world = build_world(args)
    except (ConfigurationError, ValueError) as error:
        print(f"lps_emulator: {error}", file=sys.stderr)
        return EXIT_USAGE
    # SIGINT/SIGTERM end the real-time loop at its next wait; SIGUSR1 unplugs and replugs.
    stop, replug = SignalRequest().listen(), SignalRequest().listen([signal.SIGUSR1])
    device = PtyDevice(args.link)
    node = SnifferNodeEmulator(device, args.garbage_probability, args.cut_probability, not args.no_banner, args.seed,
                               args.corrupt_probability)
    truth = open(args.truth, "w", buffering=1) if args.truth else None  # noqa: SIM115 - closed below
    try:
        if truth is not None:
            truth.write(json.dumps(scenario_record(world)) + "\n")
        print(f"ready {device.link_path}", flush=True)
        run(world, node, args.duration_s, truth, stop, replug)
    finally:
        device.close()
        if truth is not None:
            truth.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
