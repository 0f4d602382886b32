"""record: write the named topics into a ROS 2 MCAP bag (rosbag2 is not installable here; on
the Pi `ros2 bag record` serves).

    record OUTPUT_DIR TOPIC [TOPIC ...] [--duration S] [--count N] [--qos auto|sensor|reliable]
           [--wait-timeout S] [--ros-args ...]

Each topic's type is the one its publishers have on the graph (waited for up to
--wait-timeout). Messages are written as the CDR received, never deserialised, logged at
their receive time (system clock, ns): the order `play` and `replay` read them back in.
`--qos auto` (default) subscribes as the publishers offer (best effort to a sensor-data
publisher, transient local to a latched one), `sensor` best effort, `reliable` reliable;
the queue is 10,000 deep in every case. Stops on Ctrl-C or SIGTERM, after --duration seconds
or after --count messages (all topics together), having written what had arrived by then (up
to 1 s of it, for a recorder behind its publishers), and prints one line with the messages
per topic. Exit 0: the bag was written; 1: nothing arrived (no bag is kept); 2: the arguments
cannot be recorded (one line says why).
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from uwb_bag.recording import (
    BagRecorder,
    NothingRecorded,
    RecordedTopic,
    RecordingError,
    SubscriptionPolicy,
    bag_recording,
    check_new_output,
    offered_qos,
    subscription_policy,
    summary_line,
    typestore_for,
)
from uwb_bag.ros.message_types import message_class
from uwb_common.core.arguments import path_argument, topic_argument
from uwb_common.core.exit_codes import EXIT_FAILED, EXIT_USAGE
from uwb_common.core.signals import SignalRequest

# Deep enough for 1 kHz to ride out 10 s of a recorder starved of CPU: with 1000, two live
# flights side by side on 2 cores lost 124-150 TDOA in one recording of eight, twice; with
# 10,000 none in a run of eight.
QUEUE_DEPTH = 10000
# The loop re-checks the stop conditions at least this often (s): a signal is seen within it.
_SPIN_TIMEOUT_S = 0.1
_GRAPH_POLL_S = 0.05
# On a stop, what still waits in the subscriptions is written for at most this long (s), well
# inside the 2 s a process has to stop in.
TAKE_WAITING_FOR_S = 1.0


def parse_arguments(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="record", description=__doc__.split("\n\n")[0])
    parser.add_argument("output", type=path_argument, metavar="OUTPUT_DIR", help="bag directory to create")
    parser.add_argument("topics", nargs="+", type=topic_argument, metavar="TOPIC")
    parser.add_argument("--duration", type=float, default=math.inf, metavar="S", help="stop after S seconds")
    parser.add_argument("--count", type=int, default=None, metavar="N",
                        help="stop after N messages, all topics together")
    parser.add_argument("--qos", choices=("auto", "sensor", "reliable"), default="auto",
                        help="auto: as the publishers offer; sensor: best effort; reliable: reliable")
    parser.add_argument("--wait-timeout", type=float, default=10.0, metavar="S",
                        help="how long to wait for each topic's publisher")
    # Intermixed: `record out imu --duration 5 tdoa` names two topics, as the user meant.
    arguments = parser.parse_intermixed_args(argv)
    for name in ("duration", "wait_timeout"):
        if not getattr(arguments, name) > 0:  # NaN too
            parser.error(f"--{name.replace('_', '-')} must be > 0")
    if arguments.count is not None and arguments.count < 1:
        parser.error("--count must be ≥ 1")
    return arguments


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_arguments = argv[argv.index("--ros-args"):] if "--ros-args" in argv else []
    arguments = parse_arguments(argv[:len(argv) - len(ros_arguments)])
    # Why recording ends (None: it goes on): SIGINT/SIGTERM, or a limit. Never in the middle of
    # a write to the bag: the signals only name the reason, the loop ends between two messages.
    stop = SignalRequest().listen()
    try:
        check_new_output(arguments.output)
    except RecordingError as error:
        print(f"record: {error}", file=sys.stderr)
        return EXIT_USAGE
    try:
        # rclpy's own handlers would shut the context down and raise KeyboardInterrupt in the
        # middle of a write; SignalRequest lets the loop end the recording between two messages.
        rclpy.init(args=["record", *ros_arguments], signal_handler_options=SignalHandlerOptions.NO)
    except (_rclpy.RCLError, _rclpy.UnknownROSArgsError) as error:  # an incomplete or unknown --ros-args option
        reason = (f"unknown argument(s) {error}" if isinstance(error, _rclpy.UnknownROSArgsError)
                  else str(error).strip().splitlines()[0].split(", at /")[0])
        print(f"record: --ros-args: {reason}", file=sys.stderr)
        return EXIT_USAGE
    node = None
    try:
        node = Node("record")
        return _record(node, arguments, stop)
    except RecordingError as error:
        print(f"record: {error}", file=sys.stderr)
        return EXIT_USAGE
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


def _record(node: Node, arguments: argparse.Namespace, stop: SignalRequest) -> int:
    names = list(dict.fromkeys(_resolve(node, topic) for topic in arguments.topics))  # once each, in order
    publishers = _wait_for_publishers(node, names, arguments.wait_timeout, stop)
    if publishers is None:
        print(f"record: stopped by {stop.reason} while waiting for publishers; nothing recorded", file=sys.stderr)
        return EXIT_FAILED
    topics, message_classes, policies = [], [], []
    for name in names:
        topic, message_type = _recorded_topic(name, publishers[name])
        policy = subscription_policy(arguments.qos, topic.offered_qos)
        if policy.unheard_publishers:
            print(f"record: warning: {policy.unheard_publishers} publisher(s) of {name} offer best effort: "
                  f"--qos {arguments.qos} receives nothing from them (--qos auto or sensor would)", file=sys.stderr)
        topics.append(topic)
        message_classes.append(message_type)
        policies.append(policy)
    typestore = typestore_for([topic.msgtype for topic in topics])
    _warn_about_other_definitions(topics, publishers, typestore)
    elapsed_s = 0.0
    try:
        with bag_recording(arguments.output, topics, typestore, arguments.count) as recorder:
            subscriptions = [
                node.create_subscription(message_type, topic.name, _writer_of(recorder, index),
                                         _qos_profile(policy), raw=True)
                for index, (topic, message_type, policy) in enumerate(zip(topics, message_classes, policies,
                                                                          strict=True))]
            described = [f"{topic.name} ({topic.msgtype}, {policy.describe()})"
                         for topic, policy in zip(topics, policies, strict=True)]
            print(f"record: recording {', '.join(described)} into {arguments.output}", flush=True)
            start_s = time.monotonic()
            _spin_until_stopped(node, recorder, arguments.duration, stop)
            record_waiting(subscriptions, message_classes, recorder)
            elapsed_s = time.monotonic() - start_s
            for subscription in subscriptions:  # nothing arrives while the bag is closed
                node.destroy_subscription(subscription)
            counts = list(recorder.counts)
            recorder.metadata.update({
                "recorder": "uwb_bag record", "qos": arguments.qos, "stopped_by": stop.reason,
                "subscriptions": "; ".join(f"{t.name} {p.describe()}" for t, p in zip(topics, policies, strict=True)),
            })
    except NothingRecorded:
        print(f"record: nothing arrived on {', '.join(names)} in {elapsed_s:.1f} s (stopped by {stop.reason}); "
              "no bag written", file=sys.stderr)
        return EXIT_FAILED
    except OSError as error:  # the disk filled up or went away: the partial bag is removed
        print(f"record: cannot write {error.filename or arguments.output}: {error.strerror or error}; "
              "nothing kept", file=sys.stderr)
        return EXIT_USAGE
    print(f"record: {summary_line(arguments.output, topics, counts, elapsed_s, stop.reason)}", flush=True)
    return 0


def _spin_until_stopped(node: Node, recorder: BagRecorder, duration_s: float, stop: SignalRequest) -> None:
    """spin_once in a loop (rclpy 7.1's EventsExecutor.spin() busy-waits and never returns to
    Python for a signal), until a signal, `duration_s` or the recorder's message limit."""
    executor = EventsExecutor()
    executor.add_node(node)
    deadline_s = time.monotonic() + duration_s
    try:
        while stop.reason is None:
            executor.spin_once(timeout_sec=max(0.0, min(_SPIN_TIMEOUT_S, deadline_s - time.monotonic())))
            if recorder.full:
                stop.reason = "--count"
            elif time.monotonic() >= deadline_s:
                stop.reason = "--duration"
    finally:
        executor.shutdown()


def record_waiting(subscriptions: list, message_classes: list, recorder: BagRecorder) -> None:
    """Write what arrived before the stop but still waits in the subscriptions (a recorder
    behind its publishers), for at most TAKE_WAITING_FOR_S: the process still stops in time."""
    deadline_s = time.monotonic() + TAKE_WAITING_FOR_S
    for index, (subscription, message_type) in enumerate(zip(subscriptions, message_classes, strict=True)):
        while not recorder.full and time.monotonic() < deadline_s:
            with subscription.handle:
                taken = subscription.handle.take_message(message_type, True)
            if taken is None:
                break
            recorder.write(index, time.time_ns(), taken[0])


def _writer_of(recorder: BagRecorder, index: int):
    """The raw subscription's callback for topics[index]: log time = receive time."""
    write, time_ns = recorder.write, time.time_ns

    def on_message(data: bytes) -> None:
        write(index, time_ns(), data)

    return on_message


def _qos_profile(policy: SubscriptionPolicy) -> QoSProfile:
    return QoSProfile(depth=QUEUE_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE if policy.reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if policy.transient_local
                      else DurabilityPolicy.VOLATILE)


def _resolve(node: Node, topic: str) -> str:
    try:
        return node.resolve_topic_name(topic)
    except _rclpy.RCLError as error:
        reason = str(error).split(", at /")[0].removeprefix("failed to resolve name: ")
        raise RecordingError(f"topic {topic!r}: {reason}") from None


def _wait_for_publishers(node: Node, names: list[str], timeout_s: float, stop: SignalRequest) -> dict | None:
    """{name: its publishers' endpoint infos} once every name has a publisher; None when a
    signal came first; RecordingError naming the topics still unpublished after `timeout_s`."""
    deadline_s = time.monotonic() + timeout_s
    found: dict[str, list] = {}
    while True:
        for name in names:
            if name not in found:
                infos = node.get_publishers_info_by_topic(name)
                if infos:
                    found[name] = infos
        if len(found) == len(names):
            # Read again: a second publisher discovered meanwhile changes what `auto` picks.
            return {name: node.get_publishers_info_by_topic(name) or found[name] for name in names}
        if stop.reason is not None:
            return None
        if time.monotonic() > deadline_s:
            missing = [name for name in names if name not in found]
            raise RecordingError(f"no publisher on {', '.join(missing)} after {timeout_s:g} s; published now: "
                                 f"{', '.join(_published_topics(node)) or 'nothing'}")
        time.sleep(_GRAPH_POLL_S)


def _published_topics(node: Node) -> list[str]:
    """Topics with a publisher other than this node (its /rosout and /parameter_events)."""
    ours = (node.get_name(), node.get_namespace())
    return sorted(name for name, _ in node.get_topic_names_and_types()
                  if any((info.node_name, info.node_namespace) != ours
                         for info in node.get_publishers_info_by_topic(name)))


def _recorded_topic(name: str, infos: list) -> tuple[RecordedTopic, type]:
    msgtypes = sorted({info.topic_type for info in infos})
    if len(msgtypes) > 1:
        raise RecordingError(f"{name} is published as {' and '.join(msgtypes)}; a bag topic has one type")
    (msgtype,) = msgtypes
    message_type = message_class(msgtype)
    if message_type is None:
        raise RecordingError(f"{name} is {msgtype}, which is not installed here: cannot subscribe to it")
    offered = tuple(offered_qos(int(qos.history), qos.depth, int(qos.reliability), int(qos.durability),
                                qos.deadline.nanoseconds, qos.lifespan.nanoseconds, int(qos.liveliness),
                                qos.liveliness_lease_duration.nanoseconds, qos.avoid_ros_namespace_conventions)
                    for qos in (info.qos_profile for info in infos))
    return RecordedTopic(name, msgtype, offered), message_type


def _warn_about_other_definitions(topics: list[RecordedTopic], publishers: dict, typestore) -> None:
    """A publisher built from another definition of the type sends bytes the bag's (installed)
    definition misreads: say so, with both type hashes."""
    for topic in topics:
        installed = typestore.hash_rihs01(topic.msgtype)
        offered = {str(info.topic_type_hash) for info in publishers[topic.name] if info.topic_type_hash.version == 1}
        for other in sorted(offered - {installed}):
            print(f"record: warning: a publisher of {topic.name} has another definition of {topic.msgtype} "
                  f"({other}) than the one installed here ({installed}), which the bag describes it with",
                  file=sys.stderr)


if __name__ == "__main__":
    raise SystemExit(main())
