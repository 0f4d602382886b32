"""Replay recorded flights through the estimator, write the estimate as a ROS 2 bag and a
JSON report (with accuracy figures when the bag holds truth), and optionally a plot.

    replay BAG [BAG ...] --anchors ANCHORS.yaml [--params PARAMS.yaml] [--profile util]
           --output OUT_BAG_DIR --report REPORT.json [--plot PLOT.png]

Several BAGs are read as one recording (the parts of a split bag; bags that are not are
refused). Messages reach the estimator in the order they were recorded, as they reached a
live node: stamps that jump back are time jumps it restarts after. The output bag (MCAP) holds
`nav_msgs/Odometry` on `/eskf/odometry` (full covariance, data time stamps) and every TDOA
update with its innovation and gate decision on `/eskf/innovations`.
"""

from __future__ import annotations

import argparse
import json
import sys

from uwb_bag.reader import BagError, TopicLayout
from uwb_common.core.anchors import load_anchors
from uwb_common.core.arguments import path_argument, positive_number
from uwb_common.core.command import run_command
from uwb_common.core.errors import ConfigurationError
from uwb_common.core.exit_codes import EXIT_FAILED
from uwb_common.core.output_files import (
    check_writable,
    directory_written_atomically,
    write_text_atomically,
    written_atomically,
)
from uwb_common.ros.paths import resolve_path
from uwb_eskf.offline import RecordingMismatchError, add_recording_arguments, load_config, recording_layout, replay

UNITS_HINT = ("--profile util reads UTIL's g and deg/s; --imu-accel-unit and --imu-gyro-unit set other units; "
              "--anchors must be the recording's constellation in metres")


def parse_arguments(argv: list[str] | None) -> tuple[argparse.Namespace, TopicLayout]:
    parser = argparse.ArgumentParser(prog="replay", description=__doc__.split("\n\n")[0])
    parser.add_argument("bags", nargs="+", type=path_argument, metavar="BAG")
    add_recording_arguments(parser)
    parser.add_argument("--output", required=True, type=path_argument, help="output ROS 2 bag directory (MCAP)")
    parser.add_argument("--report", required=True, type=path_argument, help="JSON report path")
    parser.add_argument("--plot", type=path_argument, help="PNG: trajectory over the anchors, error with ±3σ")
    parser.add_argument("--output-rate-hz", type=positive_number, default=100.0,
                        help="estimate rate in the output bag (Hz)")
    parser.add_argument("--child-frame-id", default="base_link")
    arguments = parser.parse_args(argv)
    return arguments, recording_layout(parser, arguments)


def main(argv: list[str] | None = None) -> int:
    arguments, layout = parse_arguments(argv)
    return run_command("replay", lambda: _replay(arguments, layout), usage_errors=(ConfigurationError, BagError),
                       output=arguments.output, interrupted=f"{arguments.output} not written")


def _replay(arguments: argparse.Namespace, layout: TopicLayout) -> int:
    if arguments.output.exists():
        raise ConfigurationError(f"output {arguments.output} exists; choose a new directory")
    # Every output can be written, or nothing starts; the bag appears only when complete.
    for what, path in (("--output", arguments.output), ("--report", arguments.report), ("--plot", arguments.plot)):
        if path is not None:
            check_writable(path, what)
    anchors = load_anchors(arguments.anchors)
    config = load_config(resolve_path(arguments.params))
    try:
        with directory_written_atomically(arguments.output) as partial_bag:
            report, trajectory, flight = replay(arguments.bags, anchors, config, layout, partial_bag,
                                                arguments.output_rate_hz, arguments.child_frame_id,
                                                output_name=arguments.output.name)
    except RecordingMismatchError as error:
        raise ConfigurationError(f"{error} ({UNITS_HINT})") from None
    write_text_atomically(arguments.report, json.dumps(report, indent=2) + "\n")
    if arguments.plot is not None and len(trajectory.time_s):
        from uwb_eskf.plot import plot_replay  # matplotlib is imported only when a plot is asked for

        with written_atomically(arguments.plot) as plot:
            plot_replay(plot, trajectory.time_s, trajectory.state[:, :3], trajectory.covariance[:, :3, :3],
                        flight.truth, anchors)
    _print_summary(report)
    if "no_estimate_reason" in report:
        print(f"replay: no estimate: {report['no_estimate_reason']}", file=sys.stderr)
        return EXIT_FAILED
    return 0


def _print_summary(report: dict) -> None:
    unknown = report["skipped"]["tdoa_unknown_anchor"]
    if unknown:
        print(f"replay: skipped TDOA with anchors absent from the anchors file: {unknown}", file=sys.stderr)
    keys = ("n_imu", "n_tdoa", "n_tdoa_rejected", "rmse_m", "rmse_motion_m", "p95_error_m", "diverged",
            "wall_time_s", "realtime_factor")
    print(" ".join(f"{key}={report[key]:.3f}" if isinstance(report.get(key), float) else f"{key}={report.get(key)}"
                   for key in keys))
    print(f"recovery events: {len(report['recovery_events'])}")
    if report["imu_time_jumps"]:
        print(f"replay: the IMU stamps jumped {report['imu_time_jumps']} time(s) (a reset clock or an outage "
              "longer than imu_max_gap_s): the estimator started again at each (recovery_events)", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
