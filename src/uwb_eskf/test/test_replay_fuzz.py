"""`replay` under malformed arguments (hypothesis): exit 0, 1 or 2, never a traceback; on 2 the
last stderr line names the option or value that was wrong. The one valid recording is a 3 s
simulated flight, so a run the fuzzer leaves valid takes a fraction of a second."""

import json
import shutil

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from uwb_common.simulation.flight import FlightPlan
from uwb_common.testing.cli_fuzz import (
    BROKEN_INPUTS,
    InputPath,
    OutputPath,
    assert_follows_the_error_contract,
    files_in,
    garbage_texts,
    input_paths,
    number_texts,
    one_mutation,
    output_directory,
    output_paths,
    resolve_arguments,
    resolve_culprit,
    run_main,
)
from uwb_eskf.core.config import EskfConfig
from uwb_eskf.replay import main

PLAN = FlightPlan(duration_s=3.0, hold_s=1.0)
INPUT_NAMES = ("flight", "cut_flight", "anchors.yaml", "mm_anchors.yaml", "eskf.yaml", "bad_params.yaml",
               "flight/metadata.yaml")


@pytest.fixture(scope="module")
def inputs(tmp_path_factory, simulate_with, write_project_bag, config_dir):
    """The flight as a bag, the same bag cut in the middle of its MCAP file, its anchors (also in
    millimetres), the installed parameters and parameters that are wrong, and BROKEN_INPUTS."""
    directory = files_in(tmp_path_factory.mktemp("replay_inputs"), dict(BROKEN_INPUTS))
    write_project_bag(directory / "flight", simulate_with(EskfConfig(), 5, plan=PLAN))
    shutil.copytree(directory / "flight", directory / "cut_flight")
    (mcap,) = (directory / "cut_flight").glob("*.mcap")
    mcap.write_bytes(mcap.read_bytes()[:mcap.stat().st_size // 2])
    anchors = (config_dir / "anchors" / "util_0426.yaml").read_text()
    (directory / "anchors.yaml").write_text(anchors)
    (directory / "mm_anchors.yaml").write_text("frame_id: map\nanchors:\n" + "".join(
        f"  - {{id: {k}, position: [{1000 * k}.0, 2000.0, 300.0]}}\n" for k in range(8)))
    (directory / "eskf.yaml").write_text((config_dir / "eskf.yaml").read_text())
    (directory / "bad_params.yaml").write_text("/**/eskf_node:\n  ros__parameters:\n    tdoa_std_m: -1.0\n")
    return directory


def paths_of(*names):
    return st.one_of(input_paths(INPUT_NAMES), st.sampled_from(names).map(InputPath))


TOPICS = st.one_of(garbage_texts, st.sampled_from(["/tdoa", "/imu", "/truth", "imu", "/", "//imu", "/imu/", "~imu",
                                                   "/tdoa_data", "/does/not/exist"]))
REPLAY = one_mutation(
    valid={"<BAG>": InputPath("flight"), "--anchors": InputPath("anchors.yaml"), "--output": OutputPath("estimate"),
           "--report": OutputPath("report.json"), "--truth-topic": "/truth"},
    optional={"--params": st.sampled_from([InputPath("eskf.yaml"), "package://uwb_eskf/config/eskf.yaml"]),
              "--profile": st.just("project"), "--tdoa-topic": st.just("/tdoa"), "--imu-topic": st.just("/imu"),
              "--imu-accel-unit": st.just("m/s^2"), "--imu-gyro-unit": st.just("rad/s"),
              "--output-rate-hz": st.sampled_from(["1", "50", "200", "1e6"]),
              "--child-frame-id": garbage_texts.filter(lambda text: not text.startswith("-")),
              "--plot": st.just(OutputPath("plot.png"))},
    bad={"<BAG>": paths_of("flight", "cut_flight", "anchors.yaml", "flight/metadata.yaml"),
         "--anchors": paths_of("mm_anchors.yaml", "eskf.yaml", "flight"),
         "--params": st.one_of(paths_of("bad_params.yaml", "anchors.yaml", "flight"), st.sampled_from(
             ["package://", "package://no_such_package/x.yaml", "package://uwb_eskf/missing.yaml", "package://uwb_eskf"])),
         "--profile": st.one_of(garbage_texts, st.just("util")), "--tdoa-topic": TOPICS, "--imu-topic": TOPICS,
         "--truth-topic": TOPICS, "--imu-accel-unit": st.one_of(garbage_texts, st.sampled_from(["g", "G", "mg"])),
         "--imu-gyro-unit": st.one_of(garbage_texts, st.sampled_from(["deg/s", "rpm"])),
         "--output": output_paths("estimate"), "--report": output_paths("report.json"),
         "--plot": output_paths("plot.png"), "--output-rate-hz": number_texts()},
)


DESCRIBE_THE_RECORDING = {"--profile", "--tdoa-topic", "--imu-topic", "--truth-topic", "--imu-accel-unit",
                          "--imu-gyro-unit", "--anchors"}


def case(*arguments, culprits=()):
    """An explicit example: valid arguments, then `arguments` (argparse keeps an option's last)."""
    return [InputPath("flight"), "--anchors", InputPath("anchors.yaml"), "--output", OutputPath("estimate"),
            "--report", OutputPath("report.json"), "--truth-topic", "/truth", *arguments], list(culprits)


@settings(max_examples=60, deadline=None)
@given(REPLAY)
# Bugs the fuzzing found, kept as examples; each was a traceback: a binary anchors or params
# file (UnicodeDecodeError), package:// with no package (ament_index's ValueError), one topic
# for two streams (a reshape error), a plot path without an extension (matplotlib took the
# temporary's random part for a format, after the whole run); and an empty path was read as '.'.
@example(case("--anchors", InputPath("binary.yaml"), culprits=["--anchors", InputPath("binary.yaml")]))
@example(case("--params", InputPath("binary.yaml"), culprits=["--params", InputPath("binary.yaml")]))
@example(case("--params", "package://", culprits=["--params", "package://"]))
@example(case("--imu-topic", "/tdoa", culprits=["--imu-topic"]))
@example(case("--plot", OutputPath("blocker"), culprits=["--plot"]))
@example(case("--anchors", "", culprits=["--anchors"]))
def test_malformed_arguments_exit_2_naming_the_problem_never_a_traceback(inputs, case):
    arguments, culprits = case
    if set(culprits) & DESCRIBE_THE_RECORDING:  # the refusal may name the recording they do not fit
        culprits = [*culprits, InputPath("flight")]
    with output_directory() as outputs:
        outcome = run_main(main, resolve_arguments(arguments, outputs, inputs))
        assert_follows_the_error_contract(outcome, "replay", [resolve_culprit(c, outputs, inputs) for c in culprits])
        report = outputs / "report.json"
        if outcome.status == 0 and "--report" not in culprits:
            assert json.loads(report.read_text())["n_imu"] > 0
        if outcome.status == 2:  # a refused run leaves no estimate bag and no report
            assert not report.exists() and not (outputs / "estimate").exists()


def test_the_fuzzed_flight_replays_with_status_0(inputs):
    """The valid base of every example above is a run that succeeds (else the fuzz only ever
    tests refusals)."""
    arguments, _ = case()
    with output_directory() as outputs:
        outcome = run_main(main, resolve_arguments(arguments, outputs, inputs))
        assert outcome.status == 0, outcome.stderr
        assert (outputs / "estimate").is_dir() and json.loads((outputs / "report.json").read_text())["n_imu"] > 0
