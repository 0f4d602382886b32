"""`uwb-evaluate` under malformed arguments (hypothesis), in this process: exit 0, 1 or 2, never
a traceback; on 2 the last stderr line names the option or value that was wrong. The one valid
bag is damaged, so a run the fuzzer leaves valid fails that bag at once (exit 1) instead of
replaying a flight for seconds; --dask only gets addresses refused at once (an unreachable
scheduler costs the 3 s connect timeout, which test_uwb_evaluate covers)."""

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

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
    resolve_arguments,
    resolve_culprit,
    run_main,
)
from uwb_evaluation.evaluate_cli import main

DAMAGED_BAG = b"#ROSBAG V2.0\n" + bytes(64)
INPUT_NAMES = ("flight.bag", "other/flight.bag", "anchors.yaml", "eskf.yaml", "util_arena.yaml", "bad_params.yaml")


@pytest.fixture(scope="module")
def inputs(tmp_path_factory, util_data_dir, config_dir):
    """A damaged bag (twice, under one run name), its anchors, the installed parameters and
    parameters that are wrong, the arena, and BROKEN_INPUTS."""
    directory = files_in(tmp_path_factory.mktemp("uwb_evaluate_inputs"), {
        **BROKEN_INPUTS, "flight.bag": DAMAGED_BAG,
        "anchors.yaml": (util_data_dir / "anchors_0426.yaml").read_text(),
        "eskf.yaml": (config_dir / "eskf.yaml").read_text(),
        "bad_params.yaml": "/**/eskf_node:\n  ros__parameters:\n    tdoa_std_m: -1.0\n",
        "util_arena.yaml": (config_dir / "environments" / "util_arena.yaml").read_text()})
    (directory / "other").mkdir()
    (directory / "other" / "flight.bag").write_bytes(DAMAGED_BAG)
    return directory


TOPICS = st.one_of(garbage_texts, st.sampled_from(["/tdoa", "/imu", "/truth", "imu", "/", "//imu", "/imu/", "~imu"]))
# Refused before any connection: no scheme, a bad port, an unknown scheme or one that needs set-up.
DASK_ADDRESSES = st.one_of(garbage_texts.filter(lambda text: ":" not in text), st.sampled_from(
    ["", ":", "tcp://", "tcp://[::1", "udp://127.0.0.1:1", "inproc://x", "tls://127.0.0.1:1", "ucx://127.0.0.1:1"]))
SETTINGS = st.one_of(garbage_texts, st.sampled_from(
    ["tdoa_std_m=-1", "tdoa_std_m=x", "tdoa_std_m=[", "tdoa_std_m=", "no_such_parameter=1", "=1", "publish_rate_hz=0",
     "tdoa_std_m=.nan", "lever_arm_m=[0, 0]"]))
EVALUATE = one_mutation(
    valid={"<BAG>": InputPath("flight.bag"), "--anchors": InputPath("anchors.yaml"), "--profile": "util",
           "--output-dir": OutputPath("report")},
    optional={"--params": st.sampled_from([InputPath("eskf.yaml"), "package://uwb_eskf/config/eskf.yaml"]),
              "--environment": st.just(InputPath("util_arena.yaml")), "--sigma-m": st.sampled_from(["0.05", "0.3"]),
              "--span": st.sampled_from(["motion", "whole"]), "--set": st.just("tdoa_std_m=0.2"),
              "--jobs": st.sampled_from(["1", "2"])},
    bad={"<BAG>": input_paths(INPUT_NAMES), "--anchors": input_paths(INPUT_NAMES),
         "--params": st.one_of(input_paths(INPUT_NAMES), st.sampled_from(
             ["package://", "package://no_such_package/x.yaml", "package://uwb_eskf/missing.yaml"])),
         "--profile": st.one_of(garbage_texts, st.just("UTIL")), "--tdoa-topic": TOPICS, "--imu-topic": TOPICS,
         "--truth-topic": TOPICS, "--imu-accel-unit": garbage_texts, "--imu-gyro-unit": garbage_texts,
         "--environment": input_paths(INPUT_NAMES), "--sigma-m": number_texts(),
         "--span": st.one_of(garbage_texts, st.just("MOTION")), "--set": SETTINGS,
         "--jobs": st.one_of(number_texts(), st.sampled_from(["1.5", "0"])), "--dask": DASK_ADDRESSES,
         "--output-dir": st.sampled_from([OutputPath(""), OutputPath("blocker"), OutputPath("blocker/report"),
                                          OutputPath("new/folders/report")])},
    required=("<BAG>", "--anchors", "--output-dir"),
)


def case(*arguments, culprits=()):
    """An explicit example: valid arguments, then `arguments` (argparse keeps an option's last)."""
    return [InputPath("flight.bag"), "--anchors", InputPath("anchors.yaml"), "--profile", "util",
            "--output-dir", OutputPath("report"), *arguments], list(culprits)


@settings(max_examples=50, deadline=None)
@given(EVALUATE)
# Bugs the fuzzing found, kept as examples: --dask tls://… (no TLS context) and ucx://… (no ucx)
# raised distributed's TypeError, a traceback.
@example(case("--dask", "tls://127.0.0.1:1", culprits=["--dask"]))
@example(case("--dask", "ucx://127.0.0.1:1", culprits=["--dask"]))
@example(case(InputPath("other/flight.bag"), culprits=[InputPath("other/flight.bag")]))  # two bags, one run name
def test_malformed_arguments_exit_2_naming_the_problem_never_a_traceback(inputs, case):
    arguments, culprits = case
    with output_directory() as outputs:
        outcome = run_main(main, resolve_arguments(arguments, outputs, inputs))
        assert_follows_the_error_contract(outcome, "uwb-evaluate",
                                          [resolve_culprit(c, outputs, inputs) for c in culprits])
        assert outcome.status != 0  # the damaged bag gives no result to report
        if outcome.status == 1:  # the bag (or the file given as one) failed, and said why
            assert " failed: cannot read " in outcome.stdout
        report = outputs / "report" / "report.json"
        assert not report.exists()


def test_the_fuzzed_evaluation_fails_its_damaged_bag_with_status_1(inputs):
    """The valid base of the examples above gets as far as replaying the bag (else the fuzz only
    ever tests refusals)."""
    arguments, _ = case("--params", InputPath("eskf.yaml"), "--environment", InputPath("util_arena.yaml"))
    with output_directory() as outputs:
        outcome = run_main(main, resolve_arguments(arguments, outputs, inputs))
        assert outcome.status == 1, outcome.stderr
        assert outcome.stdout.startswith("[1/1] flight failed: cannot read")
        assert outcome.stderr.endswith("every run failed; no report written\n")
