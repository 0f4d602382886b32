"""play: publish a ROS 1 or ROS 2 bag's topics with their recorded timing (rosbag2 plays no
ROS 1 bags and is not installable here; on the Pi `ros2 bag play` serves ROS 2 bags too).

    play BAG [BAG ...] [--profile util] [--rate R] [--start-offset S] [--duration S] [--loop]
         [--topics T ...] [--remap FROM:=TO ...] [--namespace NS] [--clock [HZ]]
         [--wait-for TOPIC ...] [--ros-args ...]

Messages go out at their log times scaled by `--rate`, reliably and with none dropped: a
reliable subscriber that falls too far behind holds the player back (it then runs late)
rather than lose a sample, as a replay into a node must not. `--profile util` republishes UTIL data
as `tdoa` (uwb_tdoa_msgs/Tdoa), SI `imu` and `truth`; `--namespace` puts every topic under
/NS (one player per agent); `--clock` publishes /clock for nodes with use_sim_time. Several
BAGs are one recording. A damaged bag is played up to the damage, then the player says what
broke and exits 1.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import rclpy
from rclpy.duration import Duration
from rclpy.exceptions import NameValidationException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from uwb_bag.play_summary import summary_line
from uwb_bag.playback import BagPlayback, PlayedTopic
from uwb_bag.reader import BagError
from uwb_bag.ros.message_types import message_class
from uwb_common.core.arguments import path_argument
from uwb_common.core.exit_codes import EXIT_FAILED, EXIT_USAGE
from uwb_common.core.signals import ignore_stop_signals, stop_on_first_signal
from uwb_common.ros.node_main import init_rclpy, shutdown_rclpy
from uwb_common.ros.stamps import to_stamp

# Keep-all: a keep-last writer overwrites what a lagging reader has not acknowledged yet.
PUBLISHER_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
# At its end the player waits up to this long (s) for its reliable subscribers to acknowledge
# everything: one behind real time (a node catching up, its queue full) has not received the
# rest yet, and what is unacknowledged when the player goes is lost to it.
DELIVERY_TIMEOUT_S = 60.0
# A keep-all writer whose history is full of unacknowledged samples refuses the next one (after
# DDS's own blocking time); the player then waits this long at a time for the readers.
_BACKPRESSURE_WAIT = Duration(seconds=0.1)
# Slower, a message of a long bag would be due further ahead than time.sleep() can wait.
MIN_RATE = 1e-3


class UsageError(Exception):
    """A name the arguments give cannot be published or waited for; the message says which."""


def parse_arguments(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="play", description=__doc__.split("\n\n")[0])
    parser.add_argument("bags", nargs="+", type=path_argument, metavar="BAG")
    parser.add_argument("--profile", choices=("project", "util"), default="project",
                        help="util: republish /tdoa_data, /imu_data, /pose_data as tdoa, SI imu, truth")
    parser.add_argument("--topics", nargs="+", default=[], metavar="TOPIC", help="only these bag topics")
    parser.add_argument("--remap", action="append", default=[], metavar="FROM:=TO",
                        help="publish bag topic FROM (or the profile's name FROM) as TO")
    parser.add_argument("--namespace", default="", help="publish every topic under /NAMESPACE")
    parser.add_argument("--rate", type=float, default=1.0, help="bag seconds per wall second")
    parser.add_argument("--start-offset", type=float, default=0.0, metavar="S", help="skip the first S s of the bag")
    parser.add_argument("--duration", type=float, default=math.inf, metavar="S", help="play S s of the bag")
    parser.add_argument("--loop", action="store_true", help="start again at the end, until interrupted")
    parser.add_argument("--clock", type=float, nargs="?", const=100.0, default=None, metavar="HZ",
                        help="publish /clock at HZ (default 100) with the bag's time")
    parser.add_argument("--wait-for", action="append", default=[], metavar="TOPIC",
                        help="start once TOPIC (a published name) has a subscriber")
    parser.add_argument("--wait-timeout", type=float, default=30.0, metavar="S")
    arguments = parser.parse_args(argv)
    for name in ("rate", "wait_timeout", "duration"):
        if not getattr(arguments, name) > 0:
            parser.error(f"--{name.replace('_', '-')} must be > 0")
    if arguments.rate < MIN_RATE:
        parser.error(f"--rate must be ≥ {MIN_RATE:g} (bag seconds per wall second)")
    if not (math.isfinite(arguments.start_offset) and arguments.start_offset >= 0):
        parser.error("--start-offset must be a finite number ≥ 0")
    if arguments.clock is not None and not (math.isfinite(arguments.clock) and arguments.clock > 0):
        parser.error("--clock must be a rate > 0 Hz")
    if not math.isfinite(arguments.rate):
        parser.error("--rate must be finite")
    arguments.remaps = {}
    for remap in arguments.remap:
        source, separator, target = remap.partition(":=")
        if not (separator and source and target):
            parser.error(f"--remap takes FROM:=TO, got {remap!r}")
        arguments.remaps[source] = target
    return arguments


class Player:
    def __init__(self, node: Node, playback: BagPlayback, namespace: str, clock_rate_hz: float | None) -> None:
        self._node, self._playback = node, playback
        self.published = 0
        self.late = 0  # messages published more than 5 ms after their due time
        self.held_back = 0  # publications refused until a slow reliable subscriber caught up
        # Under a namespace every name becomes relative, so the node's namespace applies.
        names = [topic.name.lstrip("/") if namespace else topic.name for topic in playback.topics]
        played_on: dict[str, PlayedTopic] = {}
        for topic, name in zip(playback.topics, names, strict=True):
            # Profile names are valid: a name that is not came from --remap.
            full_name = _resolve(node, name, f"--remap: cannot publish {topic.source} as")
            other = played_on.setdefault(full_name, topic)
            if other.msgtype != topic.msgtype:  # rcl refuses a second type on one topic
                raise UsageError(f"{other.source} and {topic.source} would both be published on {full_name}, as "
                                 f"{other.msgtype} and {topic.msgtype}: --remap one of them elsewhere")
        self._publishers = [_publisher(node, message_class(topic.msgtype), name, PUBLISHER_QOS, topic.source)
                            for topic, name in zip(playback.topics, names, strict=True)]
        self._by_name = {publisher.topic_name: publisher for publisher in self._publishers}
        self.topic_names = sorted(self._by_name)
        self._published_by_index = [0] * len(self._publishers)
        self._clock = _publisher(node, Clock, "/clock", 10, "--clock") if clock_rate_hz else None
        # At most 2^62 ns (146 years, a /clock at the start only): 1e9 / 1e-300 Hz is no integer.
        self._clock_period_ns = int(min(1e9 / clock_rate_hz, 2 ** 62)) if clock_rate_hz else 0

    def wait_for(self, topics: list[str], timeout_s: float) -> str | None:
        """None once every topic has a subscriber, else the reason (unknown topic, timeout)."""
        deadline = time.monotonic() + timeout_s
        for topic in topics:
            name = _resolve(self._node, topic, "--wait-for")
            publisher = self._by_name.get(name)
            if publisher is None:
                return f"--wait-for {topic}: {name} is not played (played: {', '.join(sorted(self._by_name))})"
            while publisher.get_subscription_count() == 0:
                if time.monotonic() > deadline or not rclpy.ok():
                    return f"no subscriber on {name} after {timeout_s:g} s"
                time.sleep(0.01)
        return None

    def play(self, start_ns: int, stop_ns: int | None, rate: float) -> bool:
        """Publish [start_ns, stop_ns) at `rate`; False when interrupted."""
        wall_start_s = time.monotonic()
        next_clock_ns = start_ns
        publishers = self._publishers
        for log_time_ns, index, data in self._playback.messages(start_ns, stop_ns):
            delay_s = wall_start_s + (log_time_ns - start_ns) * 1e-9 / rate - time.monotonic()
            if delay_s > 0:
                time.sleep(delay_s)
            elif delay_s < -0.005:
                self.late += 1
            if not rclpy.ok():
                return False
            if self._clock is not None and log_time_ns >= next_clock_ns:
                self._clock.publish(Clock(clock=to_stamp(log_time_ns * 1e-9)))
                next_clock_ns = log_time_ns + self._clock_period_ns
            self._publish(publishers[index], data)
            self.published += 1
            self._published_by_index[index] += 1
        return True

    def published_by_topic(self) -> dict[str, int]:
        """{topic name: messages published on it}, in name order."""
        counts = dict.fromkeys(self.topic_names, 0)
        for publisher, count in zip(self._publishers, self._published_by_index, strict=True):
            counts[publisher.topic_name] += count
        return counts

    def _publish(self, publisher, data: bytes) -> None:
        """Publish `data`, waiting for the subscribers while the writer's history is full."""
        while True:
            try:
                publisher.publish(data)
                return
            except _rclpy.RCLError:
                if not rclpy.ok():  # shut down by a signal: _play_until_done_or_interrupted ends
                    raise
            self.held_back += 1
            publisher.wait_for_all_acked(_BACKPRESSURE_WAIT)

    def drain(self) -> list[str]:
        """Let reliable subscribers acknowledge what was published before the node goes (a
        signal ends the wait); the topics some subscriber of which had not after DELIVERY_TIMEOUT_S."""
        deadline_s = time.monotonic() + DELIVERY_TIMEOUT_S
        unacknowledged = []
        for publisher in self._publishers:
            while not publisher.wait_for_all_acked(_BACKPRESSURE_WAIT) and rclpy.ok():
                if time.monotonic() > deadline_s:
                    unacknowledged.append(publisher.topic_name)
                    break
        return unacknowledged


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_arguments = argv[argv.index("--ros-args"):] if "--ros-args" in argv else []
    arguments = parse_arguments(argv[:len(argv) - len(ros_arguments)])
    stop_on_first_signal()  # reading the bags' indexes takes a while: a stop then ends it, nothing played
    try:
        playback = BagPlayback(arguments.bags, arguments.profile, arguments.topics, arguments.remaps,
                               is_publishable=lambda msgtype: message_class(msgtype) is not None)
    except BagError as error:
        print(f"play: {error}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return 0
    try:
        for topic, reason in sorted(playback.skipped.items()):
            print(f"play: not playing {topic}: {reason}", file=sys.stderr)
        if not init_rclpy(["play", *ros_arguments]):
            playback.close()
            return 0
    except KeyboardInterrupt:
        playback.close()
        return 0
    except (_rclpy.RCLError, _rclpy.UnknownROSArgsError) as error:  # an incomplete or unknown --ros-args option
        playback.close()
        reason = (f"unknown argument(s) {error}" if isinstance(error, _rclpy.UnknownROSArgsError)
                  else str(error).strip().splitlines()[0].split(", at /")[0])
        print(f"play: --ros-args: {reason}", file=sys.stderr)
        return EXIT_USAGE
    node = None
    try:
        node = Node("play", namespace=arguments.namespace)
        return _run(node, playback, arguments)
    except NameValidationException as error:  # --namespace
        # rclpy's message is three lines: the reason, the name, a caret under the bad character.
        print(f"play: --namespace: {' '.join(line.strip() for line in str(error).splitlines()[:2])}",
              file=sys.stderr)
        return EXIT_USAGE
    except UsageError as error:
        if not rclpy.ok():  # a SIGTERM shut the context down while the publishers were being made
            return 0
        print(f"play: {error}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return 0
    finally:
        ignore_stop_signals()
        if node is not None:
            node.destroy_node()
        playback.close()
        shutdown_rclpy()


def _publisher(node: Node, message_type, name: str, qos, what: str):
    try:
        return node.create_publisher(message_type, name, qos)
    except _rclpy.RCLError as error:  # another type already on that name (/rosout, a remapped topic on /clock)
        raise UsageError(f"cannot publish {what} on {name}: {str(error).split(', at /')[0]}") from None


def _resolve(node: Node, topic: str, what: str) -> str:
    """`topic`'s full name in `node`'s namespace; UsageError saying `what` when it is no valid name."""
    try:
        return node.resolve_topic_name(topic)
    except _rclpy.RCLError as error:
        reason = str(error).split(", at /")[0].removeprefix("failed to resolve name: ")
        raise UsageError(f"{what} {topic!r}: {reason}") from None


def _run(node: Node, playback: BagPlayback, arguments: argparse.Namespace) -> int:
    player = Player(node, playback, arguments.namespace, arguments.clock)
    problem = player.wait_for(arguments.wait_for, arguments.wait_timeout)
    if problem is not None:
        print(f"play: {problem}", file=sys.stderr)
        return EXIT_USAGE
    # Compared before rounding to ns: round() of an offset or duration beyond 1.8e299 s overflows.
    if arguments.start_offset * 1e9 > playback.end_ns - playback.start_ns:
        print(f"play: --start-offset {arguments.start_offset:g} s is past the bag's end "
              f"({(playback.end_ns - playback.start_ns) * 1e-9:.3f} s)", file=sys.stderr)
        return EXIT_USAGE
    start_ns = playback.start_ns + round(arguments.start_offset * 1e9)
    stop_ns = None if math.isinf(arguments.duration * 1e9) else start_ns + round(arguments.duration * 1e9)
    wall_start_s = time.monotonic()
    unacknowledged = _play_until_done_or_interrupted(player, playback, arguments, start_ns, stop_ns)
    elapsed_s = time.monotonic() - wall_start_s
    print(summary_line(player.published_by_topic(), elapsed_s, player.late, player.held_back))
    if unacknowledged:
        print(f"play: warning: a reliable subscriber of {', '.join(unacknowledged)} had not acknowledged everything "
              f"{DELIVERY_TIMEOUT_S:g} s after the end; it lacks the rest", file=sys.stderr)
    if playback.damage is not None:
        print(f"play: stopped: {playback.damage}", file=sys.stderr)
        return EXIT_FAILED
    return 0


def _play_until_done_or_interrupted(player: Player, playback: BagPlayback, arguments: argparse.Namespace,
                                    start_ns: int, stop_ns: int | None) -> list[str]:
    """Play (and loop); the topics a subscriber of which had not acknowledged everything at the end."""
    try:
        while player.play(start_ns, stop_ns, arguments.rate) and arguments.loop and playback.damage is None:
            pass
        return player.drain()
    except KeyboardInterrupt:
        pass
    except _rclpy.RCLError:
        if rclpy.ok():
            raise
        # SIGTERM shut the context down between the loop's check and a publish or the drain.
    finally:
        ignore_stop_signals()  # what is left, the summary and the clean-up, runs to its end
    return []


if __name__ == "__main__":
    raise SystemExit(main())
