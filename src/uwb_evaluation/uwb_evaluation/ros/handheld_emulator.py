"""handheld_emulator: handhelds walking an environment's routes, as their LPS sniffers and IMUs see it.

    handheld_emulator --environment config/environments/cafeteria_hallway.yaml --anchors design.yaml \
        --route trajectory --route cafeteria_loop --link /tmp/lps_{index} --truth /tmp/truth_{index}.jsonl

Per agent (index i, namespace agent_i, one --route each): an LPS node in sniffer mode on a
pseudo-terminal at --link (`{index}` replaced), hearing the designed anchors in TDoA3 (the
decentralised mode) over the environment's NLOS model (the materials the placement bound
uses) plus DW1000 noise; and the IMU the same motion implies, published as sensor_msgs/Imu
on agent_i/imu (FLU body frame, m/s² and rad/s, sensor-data QoS). Both are on the host's
clock, `time.time()`: the IMU stamps directly, the packets by arriving when the driver
(`lps_driver_node` with imu_source none) maps them to that clock. As hardware would, it runs
ahead of the graph in CPU priority (nice WORLD_NICENESS, where the machine allows it).

The walkers stand still until every driver has switched its sniffer to binary mode and every
agent's IMU and TDOA topics have a subscriber (up to --wait-timeout-s), then stand --hold-s
more and walk: each filter gets the whole hold, in a fleet as alone. The
truth file of an agent (JSON lines): first the scenario (anchors, clocks, route, namespace,
`walk_span_host_time_s`), then one line per IMU sample: {"kind": "truth", "host_time_s",
"position_m"} of the IMU. Each agent's noise (IMU, ranges, NLOS) is drawn from --seed and its route's name,
not its index: a route walked alone draws what it draws in a fleet, so the two compare. A
machine too short of CPU to play a sample within --max-late-s
of its time drops it; the last line says how late the walk ran and what it dropped. Exit 0
when every route is walked, 2 on a bad argument, 1 when the drivers or subscribers never came
or SIGINT/SIGTERM stopped it first (at once).
"""

from __future__ import annotations

import argparse
import heapq
import json
import sys
import time
import zlib
from dataclasses import dataclass

import numpy as np
import rclpy
from rclpy.qos import qos_profile_sensor_data
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import Imu

from lps_driver.emulator.pty_device import PtyDevice
from lps_driver.emulator.radio import RadioScenario, RadioWorld, Reception, positions_by_id
from lps_driver.emulator.sniffer_node import SnifferNodeEmulator
from lps_driver.emulator.timeline import Lateness, paced, scenario_record
from uwb_common.core.anchors import AnchorConstellation, load_anchors
from uwb_common.core.arguments import bounded, path_argument
from uwb_common.core.errors import ConfigurationError
from uwb_common.core.exit_codes import EXIT_FAILED, EXIT_USAGE
from uwb_common.core.output_files import check_writable
from uwb_common.core.signals import SignalRequest
from uwb_common.core.time_stamps import split_seconds
from uwb_common.processes import set_own_niceness
from uwb_evaluation.core.nlos_channel import LOS_RANGE_NOISE_PER_TDOA_NOISE, NlosChannel
from uwb_evaluation.core.routes import (
    HANDHELD_IMU_NOISE,
    AntennaTrajectory,
    Gait,
    PedestrianRoute,
    route_from_environment,
    route_names,
)
from uwb_placement.core.environment import load_environment

INDEX_FIELD = "{index}"
POLL_PERIOD_S = 0.05  # while waiting for the drivers and subscribers
# The design's LOS TDOA noise (placement's default σ): each range gets σ/√2, so a LOS TDOA
# carries exactly the noise the bound assumes.
DEFAULT_RANGE_NOISE_M = 0.1 * LOS_RANGE_NOISE_PER_TDOA_NOISE
MAX_AGENTS = 32
INTERRUPTED = "handheld_emulator: interrupted before the routes were walked"
# A machine short of CPU plays a sample late; beyond this (s) it is dropped instead, so that a
# late emulator stays bounded in time and says what it lost (a second of a USB link's buffer).
DEFAULT_MAX_LATE_S = 1.0
# The emulator plays hardware (the LPS node, the IMU), which never waits for the host's CPU: it
# runs ahead of the graph it feeds. Late, it would skew the TDOA stamps (the driver stamps at
# reception) against the IMU's (stamped with the schedule).
WORLD_NICENESS = -10


def namespace(index: int) -> str:
    return f"agent_{index}"


def path_template(text: str) -> str:
    if not text.strip():
        raise argparse.ArgumentTypeError(f"empty path {text!r}")
    return text


def parse_arguments(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="handheld_emulator", description=__doc__.split("\n\n")[0])
    parser.add_argument("--environment", required=True, type=path_argument, help="environment YAML (NLOS, routes)")
    parser.add_argument("--anchors", required=True, type=path_argument, help="the designed anchors (YAML)")
    parser.add_argument("--route", action="append", default=[], metavar="NAME",
                        help="a trajectory sample set of the environment, one per agent (default: its default one)")
    parser.add_argument("--link", required=True, type=path_template,
                        help="path each driver opens; {index} is replaced by the agent's index")
    parser.add_argument("--truth", type=path_template, help="truth file (JSON lines) per agent; {index} as for --link")
    parser.add_argument("--imu-rate-hz", type=bounded(10.0, 2000.0, "Hz"), default=420.0)
    parser.add_argument("--imu-frame-id", default="imu_link")
    parser.add_argument("--hold-s", type=bounded(0.0, 600.0, "s"), default=5.0,
                        help="standing still before walking (the filter levels and starts)")
    parser.add_argument("--speed-m-s", type=bounded(0.1, 3.0, "m/s"), default=Gait.speed_m_s, help="walking speed")
    parser.add_argument("--lever-arm-m", type=float, nargs=3, default=(0.0, 0.0, 0.0), metavar=("X", "Y", "Z"),
                        help="IMU -> UWB antenna in the body frame (the filter's lever_arm_m)")
    parser.add_argument("--range-noise-m", type=bounded(0.0, 10.0, "m"), default=DEFAULT_RANGE_NOISE_M,
                        help="DW1000 range noise std (LOS)")
    parser.add_argument("--wait-timeout-s", type=bounded(0.0, 3600.0, "s"), default=30.0,
                        help="how long to wait for the drivers and the IMU and TDOA subscribers")
    parser.add_argument("--max-late-s", type=bounded(0.0, 3600.0, "s"), default=DEFAULT_MAX_LATE_S,
                        help="a sample the machine could not play within this of its time is dropped, as a "
                             "device's link would lose it (the walk ends on schedule)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    agents = max(len(args.route), 1)
    if agents > MAX_AGENTS:
        parser.error(f"at most {MAX_AGENTS} agents (--route given {agents} times)")
    for option in ("link", "truth"):
        value = getattr(args, option)
        if agents > 1 and value is not None and INDEX_FIELD not in value:
            parser.error(f"--{option} needs {INDEX_FIELD} for {agents} agents (one path each)")
    return args


@dataclass
class Agent:
    index: int
    route_name: str
    route: PedestrianRoute
    world: RadioWorld
    imu: np.ndarray  # (n, 7) stamp (route time) s, specific force, rate
    truth_m: np.ndarray  # (n, 3) IMU positions at the same stamps
    receptions: list[Reception]  # what the sniffer hears over the route, in time order
    sniffer: SnifferNodeEmulator | None = None
    publisher: object = None
    truth_file: object = None


def build_agents(args: argparse.Namespace) -> list[Agent]:
    """Routes, radio worlds and IMU of every agent (ConfigurationError/ValueError on bad input)."""
    environment = load_environment(args.environment)
    anchors = load_anchors(args.anchors)
    names = args.route or route_names(environment)[:1]
    if not names:
        raise ConfigurationError(f"{args.environment}: no trajectory sample set to walk")
    channel = NlosChannel(environment, anchors)
    gait = Gait(speed_m_s=args.speed_m_s)
    agents = []
    for index, name in enumerate(names):
        route = route_from_environment(environment, name, args.hold_s, gait)
        seed = route_seed(args.seed, name)
        motion, imu = route.imu(args.imu_rate_hz, HANDHELD_IMU_NOISE, np.random.default_rng(seed))
        world = radio_world(anchors, AntennaTrajectory(route, args.lever_arm_m), channel, args.range_noise_m, seed)
        # Computed before the walk: the radio model costs more CPU than the walk itself.
        receptions = list(world.receptions(route.duration_s))
        agents.append(Agent(index, name, route, world, imu.imu, motion.position_m, receptions))
    return agents


def route_seed(seed: int, route_name: str) -> int:
    """The seed of an agent's noise: the job's seed and its route, whatever the agent's index."""
    return int(np.random.SeedSequence([seed, zlib.crc32(route_name.encode())]).generate_state(1)[0])


def radio_world(anchors: AnchorConstellation, trajectory: AntennaTrajectory, channel: NlosChannel,
                range_noise_m: float, seed: int) -> RadioWorld:
    return RadioWorld(RadioScenario(anchor_positions_m=positions_by_id(anchors), trajectory=trajectory,
                                    protocol="tdoa3", noise_stddev_m=range_noise_m, tag_link_error=channel,
                                    seed=seed))


def timeline(agents: list[Agent]):
    """(route time s, kind, agent, item) of every IMU sample and sniffer reception, in time order."""
    def imu_events(agent: Agent):
        for k, row in enumerate(agent.imu):
            yield row[0], 0, agent.index, k

    def radio_events(agent: Agent):
        for reception in agent.receptions:
            yield reception.time_s, 1, agent.index, reception

    return heapq.merge(*(imu_events(agent) for agent in agents), *(radio_events(agent) for agent in agents),
                       key=lambda event: event[:3])


def imu_message(frame_id: str, rate_hz: float) -> Imu:
    """The template every sample fills: the noise's per-sample variances, no orientation."""
    message = Imu()
    message.header.frame_id = frame_id
    message.orientation_covariance[0] = -1.0
    for k in (0, 4, 8):
        message.linear_acceleration_covariance[k] = HANDHELD_IMU_NOISE.accel_noise_density ** 2 * rate_hz
        message.angular_velocity_covariance[k] = HANDHELD_IMU_NOISE.gyro_noise_density ** 2 * rate_hz
    return message


def wait_until_connected(agents: list[Agent], node, stop: SignalRequest, timeout_s: float) -> bool:
    """Until every sniffer is in binary mode and both of every agent's topics, its IMU and its
    driver's TDOA, have a subscriber: the filter then takes the whole hold (it starts from
    the TDOA, and when it starts shapes the whole walk's estimate)."""
    deadline = time.monotonic() + timeout_s

    def connected(agent: Agent) -> bool:
        return (agent.sniffer.binary_mode and agent.publisher.get_subscription_count() > 0
                and node.count_subscribers(f"{namespace(agent.index)}/tdoa") > 0)

    while not stop.is_set():
        for agent in agents:
            agent.sniffer.read_host_commands()
        if all(connected(agent) for agent in agents):
            return True
        if time.monotonic() > deadline:
            waiting = [namespace(agent.index) for agent in agents if not connected(agent)]
            print(f"handheld_emulator: no driver in binary mode, or no IMU or TDOA subscriber, after {timeout_s:g} s "
                  f"for {', '.join(waiting)}", file=sys.stderr)
            return False
        stop.wait(POLL_PERIOD_S)
    return False


def walk(agents: list[Agent], message: Imu, stop: SignalRequest, lateness: Lateness, max_late_s: float) -> bool:
    """Play every agent's IMU and receptions in real time; True when the routes were walked.
    `lateness` learns how far behind real time the machine let it run, and what it dropped
    for being later than `max_late_s`."""
    start_s = time.time()
    for agent in agents:
        if agent.truth_file is not None:
            header = {**scenario_record(agent.world), "namespace": namespace(agent.index), "route": agent.route_name,
                      "walk_span_host_time_s": [start_s + agent.route.hold_s, start_s + agent.route.duration_s]}
            agent.truth_file.write(json.dumps(header) + "\n")
    acceleration, rate = message.linear_acceleration, message.angular_velocity
    for route_time_s, kind, index, item in paced(timeline(agents), lambda event: event[0], start_s, stop, lateness,
                                                 max_late_s):
        agent = agents[index]
        if kind == 1:
            agent.sniffer.emit(item)
            continue
        host_time_s = start_s + route_time_s
        message.header.stamp.sec, message.header.stamp.nanosec = split_seconds(host_time_s)
        _, acceleration.x, acceleration.y, acceleration.z, rate.x, rate.y, rate.z = map(float, agent.imu[item])
        agent.publisher.publish(message)
        if agent.truth_file is not None:
            agent.truth_file.write(json.dumps({"kind": "truth", "host_time_s": host_time_s,
                                               "position_m": agent.truth_m[item].tolist()}) + "\n")
    return not stop.is_set()


def main(argv: list[str] | None = None) -> int:
    args = parse_arguments(rclpy.utilities.remove_ros_args(sys.argv[1:] if argv is None else argv))
    links = [args.link.replace(INDEX_FIELD, str(k)) for k in range(max(len(args.route), 1))]
    truths = [args.truth.replace(INDEX_FIELD, str(k)) for k in range(len(links))] if args.truth else []
    try:  # first: computing the receptions is the world's work too; and before rclpy's threads, which inherit it
        set_own_niceness(WORLD_NICENESS)
    except OSError as error:
        print(f"handheld_emulator: runs at the graph's CPU priority ({error}): on a machine short of CPU "
              "it may fall behind its schedule, and its last line says how far", file=sys.stderr)
    try:
        for what, path in [*(("--link", link) for link in links), *(("--truth", truth) for truth in truths)]:
            check_writable(path, what)
        agents = build_agents(args)
    except (ConfigurationError, ValueError) as error:
        print(f"handheld_emulator: {error}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:  # Ctrl-C while the receptions are computed (seconds)
        print(INTERRUPTED, file=sys.stderr)
        return EXIT_FAILED
    stop = SignalRequest().listen()  # SIGINT/SIGTERM: the walk ends at its next wait
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("handheld_emulator")
    try:
        for agent, link in zip(agents, links, strict=True):
            agent.sniffer = SnifferNodeEmulator(PtyDevice(link), seed=route_seed(args.seed, agent.route_name))
            agent.publisher = node.create_publisher(Imu, f"{namespace(agent.index)}/imu", qos_profile_sensor_data)
            agent.truth_file = open(truths[agent.index], "w") if truths else None  # noqa: SIM115 - closed below
            print(f"ready {namespace(agent.index)} {link}", flush=True)
        if wait_until_connected(agents, node, stop, args.wait_timeout_s):
            print(f"walking {len(agents)} route(s), the longest {max(a.route.duration_s for a in agents):.1f} s",
                  flush=True)
            lateness = Lateness()
            if walk(agents, imu_message(args.imu_frame_id, args.imu_rate_hz), stop, lateness, args.max_late_s):
                # The IMU is stamped with the schedule: a late emulator feeds the graph late.
                print(f"routes walked, {lateness.mean_s:.3f} s behind schedule on average, at most "
                      f"{lateness.largest_s:.3f} s; dropped {lateness.dropped} of {lateness.given} samples "
                      f"more than {args.max_late_s:g} s late", flush=True)
                return 0
        if stop.is_set():
            print(INTERRUPTED, file=sys.stderr)
        return EXIT_FAILED
    finally:
        for agent in agents:
            if agent.sniffer is not None:
                agent.sniffer.device.close()
            if agent.truth_file is not None:
                agent.truth_file.close()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    raise SystemExit(main())
