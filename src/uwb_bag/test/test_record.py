"""The installed `record` over DDS: what the installed `play` publishes from a real UTIL flight
arrives whole, byte for byte; signals, QoS matching and refusals (that the recording replays as
its source does: test/test_record_replay.py)."""

from __future__ import annotations

import pathlib
import re
import signal
import subprocess
import time

import pytest
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from rosbags.interfaces import QosDurability
from sensor_msgs.msg import Imu

from uwb_bag.play_summary import read_summary
from uwb_bag.playback import BagPlayback
from uwb_bag.recording import RecordedTopic, bag_recording
from uwb_bag.ros.record import QUEUE_DEPTH, record_waiting
from uwb_bag.testing import played_records
from uwb_bag.typestore import project_typestore
from uwb_common.core.anchors import load_anchors
from uwb_common.testing import executable_path

FLIGHT = "0426-traj1.bag"
PLAYED_S = 4.0  # of the flight
STOP_LIMIT_S = 2.0
PLAYED_TOPICS = ("tdoa", "imu", "truth")


def run_record(*arguments: str, timeout_s: float = 30.0) -> subprocess.CompletedProcess:
    return subprocess.run([str(executable_path("uwb_bag", "record")), *arguments], capture_output=True, text=True,
                          stdin=subprocess.DEVNULL, timeout=timeout_s)


def source_window(util_data_dir: pathlib.Path, duration_s: float) -> tuple[dict[str, list[bytes]], list]:
    """What `play --profile util --duration S` publishes: {topic: [CDR, ...]} and (log time, topic, CDR)."""
    records = played_records([util_data_dir / FLIGHT], "util", duration_s)
    by_topic: dict[str, list[bytes]] = {}
    for _, topic, data in records:
        by_topic.setdefault(topic, []).append(data)
    return by_topic, records


def recorded(bag: pathlib.Path) -> tuple[dict[str, list[bytes]], list[int], dict]:
    """{topic: [CDR, ...]} in log-time order, the log times, and {topic: connection} of a bag."""
    with AnyReader([bag]) as reader:
        by_topic: dict[str, list[bytes]] = {}
        log_times = []
        for connection, log_time_ns, raw in reader.messages():
            by_topic.setdefault(connection.topic, []).append(bytes(raw))
            log_times.append(log_time_ns)
        return by_topic, log_times, {connection.topic: connection for connection in reader.connections}


def test_every_message_play_publishes_is_recorded_as_its_cdr(
        launch_node, tmp_path, util_data_dir):
    expected, records = source_window(util_data_dir, PLAYED_S)
    bag = tmp_path / "recorded"
    started_ns = time.time_ns()
    # --count ends the recording exactly when the last message is in; a lost one runs into --duration.
    recorder = launch_node("uwb_bag", "record", arguments=[str(bag), *PLAYED_TOPICS, "--qos", "reliable",
                                                            "--count", str(len(records)), "--duration", "40"])
    player = launch_node("uwb_bag", "play", arguments=[
        str(util_data_dir / FLIGHT), "--profile", "util", "--duration", str(PLAYED_S),
        *[argument for topic in PLAYED_TOPICS for argument in ("--wait-for", topic)]])
    assert player.wait(timeout_s=60) == 0, player.output()
    assert recorder.wait(timeout_s=60) == 0, recorder.output()
    published = int(re.search(r"published (\d+) messages", player.output()).group(1))
    assert published == len(records)
    assert read_summary(player.output()).published == {topic: len(data) for topic, data in expected.items()}
    summary = recorder.output().strip().splitlines()[-1]
    assert summary.startswith(f"record: {published} messages in ") and summary.endswith("stopped by --count")
    assert "warning" not in recorder.output()

    messages, log_times, connections = recorded(bag)
    assert {topic: len(data) for topic, data in messages.items()} == {topic: len(data)
                                                                      for topic, data in expected.items()}
    assert messages == expected  # the bytes play published, in the order published, per topic
    assert {topic: connection.msgtype for topic, connection in connections.items()} == {
        "/tdoa": "uwb_tdoa_msgs/msg/Tdoa", "/imu": "sensor_msgs/msg/Imu",
        "/truth": "geometry_msgs/msg/PoseWithCovarianceStamped"}
    assert started_ns < log_times[0] and log_times[-1] < time.time_ns()  # receive times on the system clock
    # At the flight's pace: the recording spans the played seconds (less what play spent waiting).
    assert (log_times[-1] - log_times[0]) * 1e-9 == pytest.approx(PLAYED_S, abs=0.3)


@pytest.mark.parametrize("signal_number", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_mid_stream_stops_it_within_2_s_with_a_complete_bag(
        signal_number, launch_node, tmp_path, util_data_dir):
    bag = tmp_path / "recorded"
    recorder = launch_node("uwb_bag", "record", arguments=[str(bag), "imu", "tdoa"])
    launch_node("uwb_bag", "play", arguments=[str(util_data_dir / FLIGHT), "--profile", "util", "--loop",
                                               "--topics", "/imu_data", "/tdoa_data",
                                               "--wait-for", "imu", "--wait-for", "tdoa"])
    recorder.wait_for_output("record: recording", timeout_s=20.0)
    time.sleep(1.5)  # streaming at ~1.2 kHz when the signal comes
    signalled_s = time.monotonic()
    recorder.send_signal(signal_number)
    assert recorder.wait(timeout_s=10.0) == 0, recorder.output()
    assert time.monotonic() - signalled_s < STOP_LIMIT_S
    summary = recorder.output().strip().splitlines()[-1]
    match = re.fullmatch(rf"record: (\d+) messages in [\d.]+ s into {re.escape(str(bag))} \(/imu (\d+), "
                         rf"/tdoa (\d+)\); stopped by {signal.Signals(signal_number).name}", summary)
    assert match, summary
    total, imu, tdoa = map(int, match.groups())
    assert imu > 1000 and tdoa > 200
    messages, _, _ = recorded(bag)
    assert {topic: len(data) for topic, data in messages.items()} == {"/imu": imu, "/tdoa": tdoa}
    playback = BagPlayback([bag])  # what `play` reads: the whole bag, nothing damaged
    try:
        assert sum(1 for _ in playback.messages()) == total
        assert playback.damage is None and not playback.read_front_to_back
    finally:
        playback.close()


def test_a_stop_writes_what_arrived_but_still_waits_in_the_subscriptions(ros_probe, tmp_path):
    reliable = QoSProfile(depth=QUEUE_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
    publisher = ros_probe.node.create_publisher(Imu, "/waiting_imu", reliable)
    # Never spun: what arrives waits in the subscription, as for a recorder behind its publisher.
    subscription = ros_probe.node.create_subscription(Imu, "/waiting_imu", lambda _: None, reliable, raw=True)
    ros_probe.spin_until(lambda: publisher.get_subscription_count() > 0, 10.0, "the subscription")
    sent = []
    for index in range(100):
        message = Imu()
        message.header.stamp.sec = index
        publisher.publish(message)
        sent.append(message)
    assert publisher.wait_for_all_acked(Duration(seconds=10))  # all of it has arrived
    typestore = project_typestore()
    with bag_recording(tmp_path / "recorded", [RecordedTopic("/waiting_imu", "sensor_msgs/msg/Imu")],
                       typestore) as recorder:
        record_waiting([subscription], [Imu], recorder)
    messages, _, _ = recorded(tmp_path / "recorded")
    assert [deserialize_message(data, Imu) for data in messages["/waiting_imu"]] == sent


def test_a_recorder_killed_outright_leaves_its_written_chunks_where_play_reads_them(
        launch_node, tmp_path, util_data_dir):
    bag = tmp_path / "recorded"
    recorder = launch_node("uwb_bag", "record", arguments=[str(bag), "imu", "tdoa"])
    launch_node("uwb_bag", "play", arguments=[str(util_data_dir / FLIGHT), "--profile", "util", "--loop",
                                               "--topics", "/imu_data", "/tdoa_data",
                                               "--wait-for", "imu", "--wait-for", "tdoa"])
    recorder.wait_for_output("record: recording", timeout_s=20.0)
    time.sleep(5.0)  # ~0.35 MB/s: the first 1 MiB chunk is on disk
    recorder.send_signal(signal.SIGKILL)
    recorder.wait(timeout_s=10.0)
    assert not bag.exists()
    (partial,) = tmp_path.glob(".recorded.partial-*")
    playback = BagPlayback([partial])
    try:
        count = sum(1 for _ in playback.messages())
        assert playback.read_front_to_back and "cut short" in playback.damage
    finally:
        playback.close()
    assert count > 2000


def test_auto_qos_receives_a_latched_topic_that_a_volatile_subscription_misses(launch_node, tmp_path, config_dir):
    anchors_file = config_dir / "anchors" / "util_0426.yaml"
    launch_node("uwb_common", "anchor_publisher", {"anchors_file": str(anchors_file)})
    result = run_record(str(tmp_path / "auto"), "anchors", "--count", "1", "--duration", "20")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "(uwb_tdoa_msgs/msg/AnchorArray, reliable, transient local)" in result.stdout
    with AnyReader([tmp_path / "auto"]) as reader:  # the bag's own definition, not a typestore of the test
        (connection,) = reader.connections
        (message,) = [reader.deserialize(raw, connection.msgtype) for _, _, raw in reader.messages()]
        assert connection.ext.offered_qos_profiles[0].durability == QosDurability.TRANSIENT_LOCAL
    anchors = load_anchors(anchors_file)
    assert [anchor.id for anchor in message.anchors] == list(anchors.ids)
    assert message.header.frame_id == anchors.frame_id

    result = run_record(str(tmp_path / "reliable"), "anchors", "--qos", "reliable", "--duration", "1.5")
    assert result.returncode == 1, result.stdout + result.stderr
    assert "record: nothing arrived on /anchors in 1.5 s (stopped by --duration); no bag written" in result.stderr
    assert not (tmp_path / "reliable").exists()


def test_auto_qos_receives_a_best_effort_publisher_that_reliable_does_not(ros_probe, tmp_path):
    publisher = ros_probe.node.create_publisher(Imu, "/probe_imu", qos_profile_sensor_data)
    sent: list[Imu] = []

    def record_while_publishing(*arguments: str) -> tuple[int, str]:
        recorder = subprocess.Popen([str(executable_path("uwb_bag", "record")), *arguments],
                                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        deadline_s = time.monotonic() + 30.0
        while recorder.poll() is None and time.monotonic() < deadline_s:
            message = Imu()
            message.header.stamp.sec = len(sent)
            message.linear_acceleration.z = 9.8 + len(sent)
            publisher.publish(message)
            sent.append(message)
            ros_probe.spin_for(0.01)
        recorder.wait(timeout=10)
        return recorder.returncode, recorder.stdout.read()

    returncode, output = record_while_publishing(str(tmp_path / "auto"), "/probe_imu", "--count", "20")
    assert returncode == 0, output
    assert "(sensor_msgs/msg/Imu, best effort)" in output
    messages, _, _ = recorded(tmp_path / "auto")
    # Compared as messages: Fast DDS leaves CDR padding bytes uninitialised on the wire, and the
    # bag holds the wire's bytes (play's, which rosbags zero-pads, compare equal byte for byte).
    received = [deserialize_message(data, Imu) for data in messages["/probe_imu"]]
    first = received[0].header.stamp.sec
    assert received == sent[first:first + 20]

    returncode, output = record_while_publishing(str(tmp_path / "reliable"), "/probe_imu", "--qos", "reliable",
                                                 "--duration", "1")
    assert returncode == 1, output
    assert ("1 publisher(s) of /probe_imu offer best effort: --qos reliable receives nothing from them "
            "(--qos auto or sensor would)") in output


def test_an_unknown_topic_exits_2_naming_it_and_what_is_published(ros_probe, tmp_path):
    ros_probe.node.create_publisher(Imu, "/probe_imu", 10)
    # Long enough for discovery to find the probe on a loaded machine (it takes ~0.1 s idle).
    result = run_record(str(tmp_path / "bag"), "/probe_imu", "no_such_topic", "--wait-timeout", "4")
    assert result.returncode == 2, result.stdout + result.stderr
    (line,) = result.stderr.splitlines()
    assert line.startswith("record: no publisher on /no_such_topic after 4 s; published now: ")
    assert "/probe_imu" in line.split("published now: ")[1].split(", ")
    assert not (tmp_path / "bag").exists()


@pytest.mark.parametrize(("arguments", "message"), [
    (["{existing}", "imu"], "record: output {existing} exists; choose a new directory"),
    (["{plain_file}/bag", "imu"], "record: cannot write output {plain_file}/bag: {plain_file} is not a directory"),
    (["{new}", "bad topic"], "record: topic 'bad topic': topic name must not contain characters other than"),
    (["{new}", "imu", "--ros-args", "--no-such-option"], "record: --ros-args: unknown argument(s)"),
    (["{new}", "imu", "--count", "0"], "record: error: --count must be ≥ 1"),
    (["{new}", "imu", "--duration", "nan"], "record: error: --duration must be > 0"),
    (["{new}", "imu", "--qos", "fast"], "record: error: argument --qos: invalid choice: 'fast'"),
])
def test_a_user_error_exits_2_with_a_line_naming_the_problem(tmp_path, arguments, message):
    paths = {"existing": tmp_path / "existing", "plain_file": tmp_path / "plain_file", "new": tmp_path / "new"}
    paths["existing"].mkdir()
    (paths["existing"] / "keep.txt").write_text("an earlier recording")
    paths["plain_file"].write_text("not a directory")
    result = run_record(*[argument.format(**paths) for argument in arguments])
    assert result.returncode == 2, result.stdout + result.stderr
    assert message.format(**paths) in result.stderr
    assert "Traceback" not in result.stderr
    assert (paths["existing"] / "keep.txt").read_text() == "an earlier recording"
    assert not paths["new"].exists()
