"""`placement evaluate|optimize` under malformed arguments (hypothesis): exit 0, 1 or 2, never a
traceback; on 2 the last stderr line names the option or value that was wrong.

Valid runs stay small (a 4 × 3 m room, one sample point, coarse heatmaps), so that a run the
fuzzer makes valid is quick rather than a long computation."""

import json
import pathlib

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
    output_paths,
    resolve_arguments,
    resolve_culprit,
    run_main,
)
from uwb_placement.cli import main

ROOM = """name: tiny_room
rooms:
  - {name: room, min: [0.0, 0.0, 0.0], max: [4.0, 3.0, 3.0]}
mounting:
  - {name: walls, kind: room_walls, room: room, z: [0.5, 2.5], spacing_m: 2.0, clearance_m: 0.1}
samples:
  centre: {kind: points, points: [[2.0, 1.5, 1.5]]}
"""
ANCHORS = """frame_id: map
anchors:
  - {id: 0, position: [0.1, 0.1, 0.5]}
  - {id: 1, position: [3.9, 0.1, 2.5]}
  - {id: 2, position: [3.9, 2.9, 0.5]}
  - {id: 3, position: [0.1, 2.9, 2.5]}
"""
INPUTS = {
    "room.yaml": ROOM,
    "anchors.yaml": ANCHORS,  # also given where an environment is expected, and the other way round
    "three_anchors.yaml": "\n".join(ANCHORS.splitlines()[:5]) + "\n",
    "nan_anchor.yaml": ANCHORS.replace("[0.1, 0.1, 0.5]", "[.nan, 0.1, 0.5]"),
}


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> pathlib.Path:
    return files_in(tmp_path_factory.mktemp("placement_inputs"), {**BROKEN_INPUTS, **INPUTS})


def floats_between(low: float, high: float):
    return st.floats(low, high).map(lambda value: f"{value:.3g}")


def regions():
    """XMIN,XMAX,YMIN,YMAX with wrong counts, order, non-numbers and extreme values."""
    return st.one_of(st.lists(number_texts(), min_size=0, max_size=6).map(",".join), garbage_texts,
                     st.sampled_from(["0,4,0,3", "4,0,0,3", "-1e308,1e308,0,3", "0,1e308,0,3", "0,4,0", "0,4,0,3,1",
                                      "0,0,0,0", "50,60,50,60"]))


COMMON_OPTIONAL = {
    "--sigma": floats_between(0.01, 1.0),
    "--height": floats_between(0.0, 3.0),
    "--resolution": st.sampled_from(["0.5", "1", "2.5"]),
    # Not "-1,5,-1,4": argparse takes it for an option (the usage shows --region=...).
    "--region": st.sampled_from(["0,4,0,3", "0.5,3.5,0.5,2.5", "1,2,1,2"]),
    "--samples": st.just("centre"),
    "--png": st.just(OutputPath("heatmap.png")),
}
COMMON_BAD = {
    "--environment": input_paths(INPUTS),
    "--sigma": number_texts(),
    "--height": number_texts(),
    "--resolution": number_texts(),
    "--region": regions(),
    "--samples": garbage_texts,
    "--report": output_paths("report.json"),
    "--png": output_paths("heatmap.png"),
}
PAIR_SPECS = st.one_of(garbage_texts, st.sampled_from(["0-9", "0-0", "1-", "-", "a-b", "0-1,0-1", "0-1,,2-3", "0-1",
                                                       "300-1", "-1-2", "0-1;2-3", "ring,all", " ring "]))
EVALUATE = one_mutation(
    valid={"--environment": InputPath("room.yaml"), "--anchors": InputPath("anchors.yaml"), "--pairs": "ring",
           "--report": OutputPath("report.json")},
    optional={**COMMON_OPTIONAL, "--pairs": st.sampled_from(["ring", "disjoint", "all", "0-1,2-3,0-2"])},
    bad={**COMMON_BAD, "--anchors": input_paths(INPUTS), "--pairs": PAIR_SPECS},
    flags=("--uniform-crb",),
)
OPTIMIZE = one_mutation(
    valid={"--environment": InputPath("room.yaml"), "--output": OutputPath("anchors_out.yaml"),
           "--report": OutputPath("report.json")},
    # Up to the 255 ids: more anchors than the room's 16 mounting candidates is valid too.
    optional={**COMMON_OPTIONAL, "--target": floats_between(0.01, 0.5), "--max-anchors": st.integers(8, 255).map(str),
              "--restarts": st.integers(0, 2).map(str), "--seed": st.integers(0, 2 ** 32).map(str),
              "--pairs": st.sampled_from(["disjoint", "ring", "all"])},
    bad={**COMMON_BAD, "--target": number_texts(), "--max-anchors": number_texts(), "--restarts": number_texts(),
         "--seed": number_texts(), "--pairs": garbage_texts, "--output": output_paths("anchors_out.yaml")},
)


EVALUATE_BASE = ["--environment", InputPath("room.yaml"), "--anchors", InputPath("anchors.yaml"), "--pairs", "ring",
                 "--report", OutputPath("report.json")]
OPTIMIZE_BASE = ["--environment", InputPath("room.yaml"), "--output", OutputPath("anchors_out.yaml"),
                 "--report", OutputPath("report.json"), "--resolution", "1"]


def case(command, *arguments, culprits=()):
    """An explicit example: the valid base arguments, then `arguments` (argparse keeps the last)."""
    return command, ([*(EVALUATE_BASE if command == "evaluate" else OPTIMIZE_BASE), *arguments], list(culprits))


@settings(max_examples=100, deadline=None)
@given(st.sampled_from(["evaluate", "optimize"]).flatmap(
    lambda command: st.tuples(st.just(command), EVALUATE if command == "evaluate" else OPTIMIZE)))
# Bugs the fuzzing found, kept as examples: a binary file's decode error named no file; a YAML
# error spanned five lines; an empty path was read as '.'; a span overflowing to inf crashed
# int() (OverflowError); a negative seed got numpy's message; a huge --restarts never ended; a
# --png path without an extension failed after the work ("Format 'x7k2q' is not supported").
@example(case("evaluate", "--anchors", InputPath("binary.yaml"), culprits=["--anchors", InputPath("binary.yaml")]))
@example(case("evaluate", "--anchors", InputPath("tabs.yaml"), culprits=["--anchors", InputPath("tabs.yaml")]))
@example(case("evaluate", "--anchors", "", culprits=["--anchors"]))
@example(case("evaluate", "--region", "0,1e308,0,3", culprits=["--region"]))
@example(case("evaluate", "--resolution", "5e-324", culprits=["--resolution", "5e-324"]))
@example(case("evaluate", "--png", OutputPath("blocker"), culprits=["--png"]))
@example(case("optimize", "--seed", "-1", culprits=["--seed"]))
@example(case("optimize", "--restarts", str(10 ** 20), culprits=["--restarts"]))
def test_malformed_arguments_exit_2_naming_the_problem_never_a_traceback(inputs, case):
    command, (arguments, culprits) = case
    with output_directory() as outputs:
        outcome = run_main(main, [command, *resolve_arguments(arguments, outputs, inputs)])
        assert_follows_the_error_contract(outcome, "placement", [resolve_culprit(c, outputs, inputs)
                                                                  for c in culprits])
        report = outputs / "report.json"
        if outcome.status == 0 and "--report" not in culprits:
            assert json.loads(report.read_text())["command"] == command
        if outcome.status == 2:  # a refused run leaves no report
            assert not report.exists()


def test_optimize_past_the_rooms_mounting_candidates_reports_the_target_infeasible(inputs):
    """Was exit 2, "the trivial layout has 16 positions, fewer than the 18 anchors asked for"."""
    command, (arguments, _) = case("optimize", "--target", "0.001", "--max-anchors", "255", "--restarts", "0")
    with output_directory() as outputs:
        outcome = run_main(main, [command, *resolve_arguments(arguments, outputs, inputs)])
        assert outcome.status == 0, outcome.stderr
        report = json.loads((outputs / "report.json").read_text())
        assert not report["target_met"] and len(report["anchors"]) == 16
