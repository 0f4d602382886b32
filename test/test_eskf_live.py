"""System tests: real UTIL flights through the installed `play` into the installed eskf_node
over DDS (loopback), set against `replay` of the same flights."""

from __future__ import annotations

import dataclasses
import subprocess
import time

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy

from uwb_bag.reader import UTIL_LAYOUT
from uwb_common.core.anchors import load_anchors
from uwb_common.testing import executable_path
from uwb_eskf.offline import load_config, replay
from uwb_evaluation import live_flight

PUBLISH_RATE_HZ = 420.0
RECEIVED = QoSProfile(depth=10_000, reliability=ReliabilityPolicy.RELIABLE)
# The outputs of live and replayed estimates are compared where their stamps agree.
SAME_STAMP_S = 1e-6


def play(bag, *arguments: str, timeout_s: float = 120.0) -> subprocess.CompletedProcess:
    command = [str(executable_path("uwb_bag", "play")), str(bag), "--profile", "util", *arguments]
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout_s)


def node_parameters(util_data_dir, namespace: str = "") -> dict:
    """The live evaluation's (uwb_evaluation.live_flight): lossless inputs in stamp order."""
    return live_flight.node_parameters(util_data_dir / "anchors_0426.yaml", namespace)


def replayed_positions(bag, util_data_dir, config_dir) -> tuple[np.ndarray, np.ndarray]:
    """The offline replay with the node's configuration (config/eskf.yaml and the playback history)."""
    config = dataclasses.replace(load_config(config_dir / "eskf.yaml"),
                                 history_length_s=live_flight.PLAYBACK_HISTORY_S)
    _, trajectory, _ = replay([bag], load_anchors(util_data_dir / "anchors_0426.yaml"), config, UTIL_LAYOUT, None,
                              PUBLISH_RATE_HZ, "base_link")
    return trajectory.time_s, trajectory.state[:, :3]


def live_positions(messages: list[Odometry]) -> tuple[np.ndarray, np.ndarray]:
    stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in messages])
    positions = np.array([(m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z)
                          for m in messages])
    return stamps, positions


def difference_to_replay(live, replayed) -> tuple[float, float]:
    """(share of live outputs whose stamp the replay also output, RMS position difference m)."""
    (live_t, live_p), (replay_t, replay_p) = live, replayed
    index = np.clip(np.searchsorted(replay_t, live_t), 0, len(replay_t) - 1)
    matched = np.abs(replay_t[index] - live_t) < SAME_STAMP_S
    difference = np.linalg.norm(live_p[matched] - replay_p[index[matched]], axis=1)
    return float(matched.mean()), float(np.sqrt(np.mean(difference ** 2)))


class OdometryRecorder:
    def __init__(self, probe, topic: str) -> None:
        self.messages: list[Odometry] = []
        probe.node.create_subscription(Odometry, topic, self.messages.append, RECEIVED)


def spin_until_outputs_stop(probe, recorders: list[OdometryRecorder], quiet_s: float = 1.0,
                            timeout_s: float = 60.0) -> None:
    """Spin until no recorder has received anything for `quiet_s`: a node the machine let fall
    behind works off what the players sent before they ended."""
    counts = [-1] * len(recorders)
    quiet_since = 0.0

    def quiet() -> bool:
        nonlocal counts, quiet_since
        now_counts = [len(recorder.messages) for recorder in recorders]
        if now_counts != counts:
            counts, quiet_since = now_counts, time.monotonic()
        return time.monotonic() - quiet_since > quiet_s

    probe.spin_until(quiet, timeout_s, "the nodes' outputs to stop")


PLAYED_S = 12.0
# A node the machine lets fall behind holds the lossless player back: 20 s of flight took the
# player 47 s here beside three busy processes (2026-12-21), and the CI machine is slower.
PLAYER_TIMEOUT_S = 10.0 * PLAYED_S


@pytest.mark.slow
@pytest.mark.timeout(2 * PLAYER_TIMEOUT_S)
@pytest.mark.parametrize("busy", [0, 3], ids=["quiet", "three_busy_processes"])
def test_a_flight_played_into_the_node_matches_its_replay(launch_node, ros_probe, util_data_dir, config_dir,
                                                          busy_processes, busy):
    """Also with three processes keeping the cores busy beside it: the node and the player
    then get what is left, and the estimate is still the replay's at every stamp."""
    bag = util_data_dir / "0426-traj1.bag"
    busy_processes(busy)
    launch_node("uwb_eskf", "eskf_node", node_parameters(util_data_dir), params_files=[config_dir / "eskf.yaml"])
    recorder = OdometryRecorder(ros_probe, "/odometry")
    player = subprocess.Popen([str(executable_path("uwb_bag", "play")), str(bag), "--profile", "util",
                               "--duration", str(PLAYED_S), "--wait-for", "imu", "--wait-for", "tdoa"],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        ros_probe.spin_until(lambda: player.poll() is not None, PLAYER_TIMEOUT_S, "the player to finish")
    finally:
        player.kill()  # when it did not finish: not left playing into the next test
    spin_until_outputs_stop(ros_probe, [recorder])
    assert player.wait() == 0, player.stdout.read()
    live = live_positions(recorder.messages)
    assert len(live[0]) > 0.9 * PUBLISH_RATE_HZ * (PLAYED_S - 2.2)  # tracking from ≈2.2 s
    matched, rms_m = difference_to_replay(live, replayed_positions(bag, util_data_dir, config_dir))
    print(f"live outputs {len(live[0])}, {matched:.1%} at replayed stamps, RMS difference {1e3 * rms_m:.3f} mm")
    assert matched > 0.98
    assert rms_m < 0.001


FIVE_FLIGHTS = ("0426-traj1.bag", "0426-traj2.bag", "0426-traj5.bag", "0426-traj6.bag", "0426-traj3.bag")
# Two cores cannot carry five real-time graphs (node + player each): the bags play at this rate.
FIVE_AGENT_RATE = 0.4
FIVE_AGENT_PLAYED_S = 8.0


@pytest.mark.slow
def test_five_agents_in_their_namespaces_each_match_their_replay(launch_node, ros_probe, util_data_dir, config_dir):
    recorders, players = [], []
    for number in range(len(FIVE_FLIGHTS)):
        namespace = f"agent{number}"
        parameters = node_parameters(util_data_dir, namespace)
        launch_node("uwb_eskf", "eskf_node", parameters, params_files=[config_dir / "eskf.yaml"],
                    ros_arguments=["-r", f"__ns:=/{namespace}"])
        recorders.append(OdometryRecorder(ros_probe, f"/{namespace}/odometry"))
    for number, flight in enumerate(FIVE_FLIGHTS):
        players.append(subprocess.Popen(
            [str(executable_path("uwb_bag", "play")), str(util_data_dir / flight), "--profile", "util",
             "--namespace", f"agent{number}", "--rate", str(FIVE_AGENT_RATE), "--duration", str(FIVE_AGENT_PLAYED_S),
             "--wait-for", "imu", "--wait-for", "tdoa"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True))
    ros_probe.spin_until(lambda: all(player.poll() is not None for player in players), 90.0, "the players to finish")
    spin_until_outputs_stop(ros_probe, recorders)
    for flight, player, recorder in zip(FIVE_FLIGHTS, players, recorders, strict=True):
        assert player.returncode == 0, player.stdout.read()
        live = live_positions(recorder.messages)
        matched, rms_m = difference_to_replay(live, replayed_positions(util_data_dir / flight, util_data_dir,
                                                                      config_dir))
        print(f"{flight}: {len(live[0])} outputs, {matched:.1%} at replayed stamps, RMS {1e3 * rms_m:.3f} mm")
        assert len(live[0]) > 0.9 * PUBLISH_RATE_HZ * (FIVE_AGENT_PLAYED_S - 3.0)
        assert matched > 0.98
        assert rms_m < 0.005
