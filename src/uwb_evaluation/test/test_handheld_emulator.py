"""handheld_emulator as a user meets it: bad arguments refused in one line, Ctrl-C obeyed at once,
the walk only once its graph listens."""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Imu

from uwb_evaluation.ros.handheld_emulator import build_agents, parse_arguments
from uwb_tdoa_msgs.msg import Tdoa

ENVIRONMENT = "environments/cafeteria_hallway.yaml"
ANCHORS = "anchors/util_0426.yaml"


def emulator_arguments(config_dir, tmp_path, *extra: str) -> list[str]:
    return ["--environment", str(config_dir / ENVIRONMENT), "--anchors", str(config_dir / ANCHORS),
            "--link", str(tmp_path / "lps_{index}"), *extra]


@pytest.mark.parametrize(("extra", "message"), [
    (("--route", "nowhere"), "no trajectory sample set 'nowhere'"),
    (("--route", "trajectory", "--route", "cafeteria_loop", "--truth", "/tmp/one_truth.jsonl"),
     "--truth needs {index} for 2 agents"),
    (("--imu-rate-hz", "0"), "must be within 10..2000 Hz"),
])
def test_a_bad_argument_is_refused_in_one_line_with_exit_2(launch_node, config_dir, tmp_path, extra, message):
    emulator = launch_node("uwb_evaluation", "handheld_emulator",
                           arguments=emulator_arguments(config_dir, tmp_path, *extra))
    assert emulator.wait(timeout_s=20) == 2
    output = emulator.output()
    assert message in output
    assert "Traceback" not in output


def test_sigint_stops_it_within_2_s_without_claiming_the_walk(launch_node, config_dir, tmp_path):
    emulator = launch_node("uwb_evaluation", "handheld_emulator",
                           arguments=emulator_arguments(config_dir, tmp_path, "--wait-timeout-s", "60"))
    emulator.wait_for_output("ready agent_0", timeout_s=20)
    assert (tmp_path / "lps_0").is_symlink()
    stopped_s = time.monotonic()
    emulator.send_signal(signal.SIGINT)
    assert emulator.wait(timeout_s=5) == 1
    assert time.monotonic() - stopped_s < 2.0
    assert "interrupted before the routes were walked" in emulator.output()
    assert not (tmp_path / "lps_0").exists()  # the port is gone with the device


def test_the_walk_waits_until_the_drivers_tdoa_has_a_subscriber(launch_node, ros_probe, config_dir, tmp_path):
    """A filter subscribed to the IMU but not yet to the TDOA would start late in the hold."""
    emulator = launch_node("uwb_evaluation", "handheld_emulator",
                           arguments=emulator_arguments(config_dir, tmp_path, "--wait-timeout-s", "60"))
    emulator.wait_for_output("ready agent_0", timeout_s=30)
    launch_node("lps_driver", "lps_driver_node", ros_arguments=["-r", "__ns:=/agent_0"],
                parameters={"port": str(tmp_path / "lps_0"), "imu_source": "none"})
    ros_probe.node.create_subscription(Imu, "/agent_0/imu", lambda _: None, qos_profile_sensor_data)
    ros_probe.spin_until(lambda: ros_probe.node.count_publishers("/agent_0/tdoa") > 0, 30.0, "the driver's tdoa")
    ros_probe.spin_for(3.0)  # the driver long in binary mode (it switches on opening the port), the IMU subscribed
    assert "walking" not in emulator.output()
    ros_probe.node.create_subscription(Tdoa, "/agent_0/tdoa", lambda _: None, qos_profile_sensor_data)
    ros_probe.spin_until(lambda: "walking" in emulator.output(), 15.0, "the walk to start")


def test_a_route_draws_the_same_noise_alone_as_in_a_fleet(config_dir, tmp_path):
    """Seeded by route, not by index: an agent alone and the same route as a fleet's third
    agent hear the same ranges and feel the same IMU, so their figures compare."""
    fleet = build_agents(parse_arguments(emulator_arguments(
        config_dir, tmp_path, "--route", "trajectory", "--route", "cafeteria_loop", "--route", "cafeteria_west")))
    alone = build_agents(parse_arguments(emulator_arguments(config_dir, tmp_path, "--route", "cafeteria_west")))
    np.testing.assert_array_equal(fleet[2].imu, alone[0].imu)
    assert [r.rx_timestamp_ticks for r in fleet[2].receptions] == [r.rx_timestamp_ticks for r in alone[0].receptions]
    assert not np.array_equal(fleet[0].imu[:100, 1:], fleet[1].imu[:100, 1:])  # routes draw apart


def test_sigint_while_it_computes_the_receptions_stops_it_within_2_s_without_a_traceback(launch_node, config_dir,
                                                                                        tmp_path):
    routes = ("trajectory", "cafeteria_loop", "hallway_out_and_back", "counter_to_hallway", "cafeteria_west")
    # Five routes with a 2-minute hold each: their receptions take 6.5 s on a fast machine (the
    # default hold's 1.7 s were over before the signal came, 2026-12-24), longer on a slow one.
    emulator = launch_node("uwb_evaluation", "handheld_emulator", arguments=emulator_arguments(
        config_dir, tmp_path, "--hold-s", "120", *(argument for route in routes for argument in ("--route", route))))
    time.sleep(2.0)
    assert "ready" not in emulator.output()
    stopped_s = time.monotonic()
    emulator.send_signal(signal.SIGINT)
    assert emulator.wait(timeout_s=5) == 1
    assert time.monotonic() - stopped_s < 2.0
    assert "interrupted before the routes were walked" in emulator.output()
    assert "Traceback" not in emulator.output()
