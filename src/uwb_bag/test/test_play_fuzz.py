"""`play` under malformed arguments (hypothesis), in this process: exit 0, 1 or 2, never a
traceback, and the ROS context shut down again; on 2 the last stderr line names the option or
value that was wrong. The one valid recording is a 3 s simulated flight played at 100× with
no --loop and no --wait-for in the valid options, so a run the fuzzer leaves valid is short."""

import shutil

import pytest
import rclpy
from hypothesis import example, given, settings
from hypothesis import strategies as st

from uwb_bag.ros.play import main
from uwb_common.core.ros_environment import require_loopback
from uwb_common.simulation.flight import FlightPlan
from uwb_common.testing.cli_fuzz import (
    BROKEN_INPUTS,
    InputPath,
    assert_follows_the_error_contract,
    files_in,
    garbage_texts,
    input_paths,
    number_texts,
    one_mutation,
    output_directory,
    resolve_arguments,
    resolve_culprit,
    run_main,
)

PLAN = FlightPlan(duration_s=3.0, hold_s=1.0)
INPUT_NAMES = ("flight", "cut_flight", "flight/metadata.yaml")


@pytest.fixture(scope="module")
def inputs(tmp_path_factory, simulate, write_project_bag):
    require_loopback()  # play publishes from this process
    directory = files_in(tmp_path_factory.mktemp("play_inputs"), dict(BROKEN_INPUTS))
    write_project_bag(directory / "flight", simulate(5, plan=PLAN))
    shutil.copytree(directory / "flight", directory / "cut_flight")
    (mcap,) = (directory / "cut_flight").glob("*.mcap")
    mcap.write_bytes(mcap.read_bytes()[:mcap.stat().st_size // 2])
    return directory


def quick_or_invalid(text: str) -> bool:
    """Not a rate that makes a valid but slow playback (the bag lasts 3 s)."""
    try:
        rate = float(text)
    except ValueError:
        return True
    return not (0 < rate < 10)


NAMES = st.one_of(garbage_texts, st.sampled_from(
    ["imu", "/imu", "tdoa", "/truth", "/", "//imu", "imu/", "~/imu", "{x}", "bad name", "1abc", "/rosout", "/clock",
     "_x", "a.b", "/parameter_events"]))
REMAPS = st.one_of(garbage_texts, st.sampled_from([":=", "/imu:=", ":=x", "/imu=x", "/imu:=a:=b"]),
                   st.tuples(st.sampled_from(["/imu", "/tdoa", "imu", "/nothing", ""]), NAMES).map(":=".join))
PLAY = one_mutation(
    valid={"<BAG>": InputPath("flight"), "--rate": "100", "--wait-timeout": "0.2"},
    optional={"--profile": st.just("project"), "--topics": st.sampled_from(["/imu", "/tdoa"]),
              "--remap": st.sampled_from(["/imu:=imu_raw", "/tdoa:=/agent/tdoa", "tdoa:=~/tdoa"]),
              "--namespace": st.sampled_from(["agent1", "/agent1", "a/b"]),
              "--start-offset": st.sampled_from(["0", "0.5", "2.9"]),
              "--duration": st.sampled_from(["0.1", "1", "inf"]), "--clock": st.sampled_from(["1", "100", "1e6"])},
    bad={"<BAG>": st.one_of(input_paths(INPUT_NAMES), st.just(InputPath("cut_flight"))),
         "--profile": st.one_of(garbage_texts, st.just("util")), "--topics": NAMES, "--remap": REMAPS,
         "--namespace": NAMES, "--rate": number_texts().filter(quick_or_invalid), "--start-offset": number_texts(),
         "--duration": number_texts(), "--clock": number_texts(), "--wait-for": NAMES,
         "--wait-timeout": number_texts()},
    required=("<BAG>",),  # left out, --rate 1 would play the bag for 3 s
)


def case(*arguments, culprits=()):
    """An explicit example: valid arguments, then `arguments` (argparse keeps an option's last)."""
    return [InputPath("flight"), "--rate", "100", "--wait-timeout", "0.2", *arguments], list(culprits)


def check_play(inputs, arguments, culprits):
    with output_directory() as outputs:
        outcome = run_main(main, resolve_arguments(arguments, outputs, inputs))
        assert_follows_the_error_contract(outcome, "play", [resolve_culprit(c, outputs, inputs) for c in culprits])
    assert not rclpy.ok(), "play left its ROS context initialised"
    return outcome


@settings(max_examples=60, deadline=None)
@given(PLAY)
# Bugs the fuzzing found, kept as examples; each was a traceback, and in this process an
# initialised context that broke every later rclpy.init(): an invalid --namespace, a --remap
# target or --wait-for topic that is no valid name, a --remap onto a played topic of another
# type or onto /rosout, a --start-offset or --duration too large to count in ns, a --clock
# whose period is no integer of ns, a --rate so slow that time.sleep() overflowed.
@example(([""], ["<BAG>", ""]))  # an empty BAG was read as '.'
@example(case("--namespace", "bad ns", culprits=["--namespace"]))
@example(case("--remap", "/imu:=bad name", culprits=["--remap", "bad name"]))
@example(case("--wait-for", "bad name", culprits=["--wait-for"]))
@example(case("--remap", "/imu:=/tdoa", culprits=["--remap"]))
@example(case("--remap", "/imu:=/rosout", culprits=["/rosout"]))
@example(case("--start-offset", "1e300", culprits=["--start-offset"]))
@example(case("--duration", "1e300"))
@example(case("--clock", "1e-300"))
@example(case("--rate", "1e-300", culprits=["--rate"]))
def test_malformed_arguments_exit_2_naming_the_problem_never_a_traceback(inputs, case):
    check_play(inputs, *case)


ROS_ARGUMENT_TOKENS = st.one_of(garbage_texts, st.sampled_from(
    ["-r", "--remap", "__ns:=/x", "__node:=other", "imu:=imu2", "-p", "x:=1", "--params-file", "/nonexistent.yaml",
     "--log-level", "bogus", "debug", "--enclave", "-e", "--", "--ros-args", ":=", "__ns:=bad ns"]))


@settings(max_examples=25, deadline=None)
@given(st.lists(ROS_ARGUMENT_TOKENS, max_size=4))
@example(["-r"])  # was an RCLError traceback from rclpy.init
@example(["--params-file", "/nonexistent.yaml"])
@example([""])  # an UnknownROSArgsError, not an RCLError
def test_malformed_ros_arguments_exit_2_naming_them(inputs, tokens):
    outcome = check_play(inputs, *case("--ros-args", *tokens))
    if outcome.status == 2 and not outcome.last_error_line.startswith("play: error:"):
        assert "--ros-args" in outcome.last_error_line


def test_the_fuzzed_flight_plays_with_status_0(inputs):
    """The valid base of the examples above plays (else the fuzz only ever tests refusals)."""
    outcome = check_play(inputs, *case())
    assert outcome.status == 0, outcome.stderr
    assert int(outcome.stdout.split("published ")[1].split()[0]) > 600  # 3 s of 200 Hz IMU and more
