"""`lps_emulator` under malformed arguments (hypothesis), in this process: exit 0, 1 or 2, never
a traceback; on 2 the last stderr line names the option or value that was wrong. The emulator
runs in real time, so valid runs last 0.05 s and the fuzzer is kept off long valid durations."""

import json

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from lps_driver.emulator.main import main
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
    short_duration_texts,
)

TDOA3_ANCHORS = "frame_id: map\nanchors:\n" + "".join(
    f"  - {{id: {anchor_id}, position: [{x}, {y}, {z}]}}\n"
    for anchor_id, (x, y, z) in zip((3, 17, 42, 200), ((0, 0, 0.2), (4, 0, 2.5), (4, 3, 0.2), (0, 3, 2.5)),
                                    strict=True))


@pytest.fixture(scope="module")
def inputs(tmp_path_factory, config_dir):
    return files_in(tmp_path_factory.mktemp("emulator_inputs"), {
        **BROKEN_INPUTS, "anchors.yaml": (config_dir / "anchors" / "util_0426.yaml").read_text(),
        "tdoa3_anchors.yaml": TDOA3_ANCHORS})


PROBABILITIES = st.one_of(number_texts(), st.floats(0, 1).map(repr))
EMULATOR = one_mutation(
    valid={"--link": OutputPath("lps0"), "--anchors": InputPath("anchors.yaml"), "--duration-s": "0.05"},
    optional={"--protocol": st.sampled_from(["tdoa2", "tdoa3"]), "--truth": st.just(OutputPath("truth.jsonl")),
              "--radius-m": st.sampled_from(["0", "1", "3.5"]), "--speed-m-s": st.sampled_from(["0", "0.1", "-2"]),
              "--height-m": st.sampled_from(["0", "1", "-0.5"]), "--anchor-ppm": st.sampled_from(["0", "25"]),
              "--anchor-drift-ppm-per-s": st.sampled_from(["0", "0.5"]), "--sniffer-ppm": st.sampled_from(["-12", "0"]),
              "--noise-m": st.sampled_from(["0", "0.1"]), "--nlos": st.sampled_from(["3:0.5", "0:2"]),
              "--packet-loss": st.sampled_from(["0", "0.5", "1"]), "--garbage-probability": st.just("0.1"),
              "--cut-probability": st.just("0.1"), "--seed": st.sampled_from(["0", "7", str(2 ** 70)])},
    bad={"--link": output_paths("lps0"), "--anchors": st.one_of(input_paths({"anchors.yaml", "tdoa3_anchors.yaml"})),
         "--protocol": garbage_texts, "--duration-s": short_duration_texts(),
         "--truth": output_paths("truth.jsonl"),
         **{option: number_texts() for option in ("--radius-m", "--speed-m-s", "--height-m", "--anchor-ppm",
                                                  "--anchor-drift-ppm-per-s", "--sniffer-ppm", "--noise-m", "--seed")},
         "--nlos": st.one_of(garbage_texts, st.tuples(st.sampled_from(["3", "0", "-1", "300", "x"]),
                                                      number_texts()).map(":".join)),
         "--packet-loss": PROBABILITIES, "--garbage-probability": PROBABILITIES, "--cut-probability": PROBABILITIES},
    flags=("--no-banner",),
    required=("--link", "--anchors"),  # left out, --duration-s would be an hour
)


def case(*arguments, culprits=()):
    """An explicit example: valid arguments, then `arguments` (argparse keeps an option's last)."""
    return ["--link", OutputPath("lps0"), "--anchors", InputPath("anchors.yaml"), "--duration-s", "0.05",
            *arguments], list(culprits)


@settings(max_examples=80, deadline=None)
@given(EMULATOR)
# Bugs the fuzzing found, kept as examples: non-finite numbers failed mid-run with a traceback
# (NaN in a clock, in math.ceil), a --truth or --link in a folder to create, under a file or
# on a directory raised OSError after the port appeared, and a tag circle of 1e16 m made the
# emulator wait a year for the first reception.
@example(case("--anchor-drift-ppm-per-s", "nan", culprits=["--anchor-drift-ppm-per-s"]))
@example(case("--sniffer-ppm", "-1e6", culprits=["--sniffer-ppm"]))
@example(case("--truth", OutputPath("new/folders/truth.jsonl")))
@example(case("--truth", OutputPath("blocker/truth.jsonl"), culprits=["--truth"]))
@example(case("--link", OutputPath(""), culprits=["--link"]))
@example(case("--radius-m", "1.7e16", culprits=["--radius-m"]))
@example(case("--nlos", "3:inf", culprits=["--nlos"]))
def test_malformed_arguments_exit_2_naming_the_problem_never_a_traceback(inputs, case):
    arguments, culprits = case
    with output_directory() as outputs:
        outcome = run_main(main, resolve_arguments(arguments, outputs, inputs))
        assert_follows_the_error_contract(outcome, "lps_emulator",
                                          [resolve_culprit(c, outputs, inputs) for c in culprits])
        if outcome.status == 0:
            assert outcome.stdout.startswith("ready ")
            assert not (outputs / "lps0").exists()  # the port is gone again
        truth = outputs / "truth.jsonl"
        if outcome.status == 0 and truth.exists():
            assert json.loads(truth.read_text().splitlines()[0])["kind"] == "scenario"


def test_the_fuzzed_emulation_runs_with_status_0(inputs):
    """The valid base of the examples above runs (else the fuzz only ever tests refusals)."""
    arguments, _ = case("--truth", OutputPath("truth.jsonl"))
    with output_directory() as outputs:
        outcome = run_main(main, resolve_arguments(arguments, outputs, inputs))
        assert outcome.status == 0, outcome.stderr
        records = [json.loads(line) for line in (outputs / "truth.jsonl").read_text().splitlines()]
        assert records[0]["kind"] == "scenario" and records[0]["protocol"] == "tdoa2"
