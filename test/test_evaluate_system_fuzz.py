"""The main job (scripts/evaluate_system.py) under malformed arguments (hypothesis), in this
process: exit 0, 1 or 2, never a traceback; on 2 the last stderr line names the option or
value that was wrong. Its valid data folder holds the anchors and a damaged flight only, and
only the UTIL part runs, so a run the fuzzer leaves valid fails that flight at once (exit 1)
instead of playing for a minute; no option is ever left out (the defaults are the real
flights and the repo's out/)."""

import importlib.util
import json
import pathlib
import sys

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

SCRIPT = pathlib.Path(__file__).resolve().parents[1] / "scripts" / "evaluate_system.py"
FLIGHT = "0426-traj5"
PART_1 = "UTIL flights through the live graph"


def load_script():
    spec = importlib.util.spec_from_file_location("evaluate_system", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


evaluate_system = load_script()


@pytest.fixture(scope="module")
def inputs(tmp_path_factory, util_data_dir, config_dir):
    directory = files_in(tmp_path_factory.mktemp("evaluate_system_inputs"), dict(BROKEN_INPUTS))
    (directory / "data").mkdir()
    (directory / "data" / "anchors_0426.yaml").write_text((util_data_dir / "anchors_0426.yaml").read_text())
    (directory / "data" / f"{FLIGHT}.bag").write_bytes(b"#ROSBAG V2.0\n" + bytes(64))
    (directory / "no_anchors").mkdir()
    (directory / "eskf.yaml").write_text((config_dir / "eskf.yaml").read_text())
    (directory / "util_arena.yaml").write_text((config_dir / "environments" / "util_arena.yaml").read_text())
    return directory


INPUT_NAMES = ("data", "no_anchors", "eskf.yaml", "util_arena.yaml", "data/anchors_0426.yaml")
MAIN_JOB = one_mutation(
    valid={"--data-dir": InputPath("data"), "--output-dir": OutputPath("out"), "--params": InputPath("eskf.yaml"),
           "--environment": InputPath("util_arena.yaml"), "--flights": FLIGHT, "--parts": "util"},
    optional={"--sigma-m": st.sampled_from(["0.05", "0.1", "1"]), "--rate": st.sampled_from(["0.5", "1", "2"]),
              "--concurrency": st.sampled_from(["1", "2"])},
    bad={"--data-dir": input_paths(INPUT_NAMES), "--output-dir": st.sampled_from(
             [OutputPath(""), OutputPath("blocker"), OutputPath("blocker/out"), OutputPath("new/folders/out")]),
         "--params": input_paths(INPUT_NAMES), "--environment": input_paths(INPUT_NAMES),
         "--sigma-m": number_texts(),
         "--flights": st.one_of(garbage_texts, st.sampled_from(["0426-traj4", "traj5", "0426-TRAJ5", "all"])),
         "--parts": st.one_of(garbage_texts, st.sampled_from(["UTIL", "all", "report"])),
         "--rate": number_texts(), "--concurrency": st.one_of(number_texts(), st.sampled_from(["1.5", "0"])),
         "--deployment-environment": input_paths(INPUT_NAMES)},
    required=(),
)


def case(*arguments, culprits=()):
    """An explicit example: valid arguments, then `arguments` (argparse keeps an option's last)."""
    return ["--data-dir", InputPath("data"), "--output-dir", OutputPath("out"), "--params", InputPath("eskf.yaml"),
            "--environment", InputPath("util_arena.yaml"), "--flights", FLIGHT, "--parts", "util", *arguments], \
        list(culprits)


@settings(max_examples=60, deadline=None)
@given(MAIN_JOB)
# Bugs the fuzzing found, kept as examples: a binary params file raised UnicodeDecodeError (a
# traceback); an empty --data-dir was the current directory ("anchors_0426.yaml: cannot read");
# argparse's errors were signed with the name of whatever ran the script.
@example(case("--params", InputPath("binary.yaml"), culprits=["--params", InputPath("binary.yaml")]))
@example(case("--data-dir", "", culprits=["--data-dir"]))
@example(case("--sigma-m", culprits=["--sigma-m"]))
def test_malformed_arguments_exit_2_naming_the_problem_never_a_traceback(inputs, case):
    arguments, culprits = case
    with output_directory() as outputs:
        outcome = run_main(evaluate_system.main, resolve_arguments(arguments, outputs, inputs))
        assert_follows_the_error_contract(outcome, "evaluate_system",
                                          [resolve_culprit(c, outputs, inputs) for c in culprits])
        summary = outputs / "out" / "summary.json"
        if outcome.status == 1 and "--output-dir" not in culprits:  # the damaged flight failed, the summary says why
            assert "error" in json.loads(summary.read_text())[PART_1][FLIGHT]


def test_the_fuzzed_job_fails_its_damaged_flight_with_status_1(inputs):
    """The valid base of the examples above gets as far as the flight (else the fuzz only ever
    tests refusals)."""
    arguments, _ = case()
    with output_directory() as outputs:
        outcome = run_main(evaluate_system.main, resolve_arguments(arguments, outputs, inputs))
        assert outcome.status == 1, outcome.stderr
        assert f"{FLIGHT}   failed: cannot read" in outcome.stdout
