"""`placement_client` under malformed arguments (hypothesis), in this process: exit 0, 1 or 2,
never a traceback; on 2 the last stderr line names the option or value that was wrong. No
placement_node runs, so a request the fuzzer leaves valid waits --timeout-s 0.05 for it and
fails (exit 1)."""

import pytest
from hypothesis import given, settings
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
    short_duration_texts,
)
from uwb_placement.ros.planner_client import main

TIMEOUT = ["--timeout-s", "0.05"]
ENVIRONMENTS = st.one_of(garbage_texts, st.sampled_from(["cafeteria_hallway", "util_arena", "package://", "-"]))


@pytest.fixture(scope="module")
def inputs(tmp_path_factory, util_data_dir):
    return files_in(tmp_path_factory.mktemp("placement_client_inputs"), {
        **BROKEN_INPUTS, "anchors.yaml": (util_data_dir / "anchors_0426.yaml").read_text()})


def after(command: str, options: st.SearchStrategy) -> st.SearchStrategy:
    """A subcommand's mutated options, after the valid --timeout-s and the subcommand."""
    return options.map(lambda case: ([*TIMEOUT, command, *case[0]], case[1]))


EVALUATE = after("evaluate", one_mutation(
    valid={"--environment": "cafeteria_hallway", "--anchors": InputPath("anchors.yaml")},
    optional={"--pairs": st.sampled_from(["disjoint", "ring", "all", "0-1,2-3"]), "--sigma": st.just("0.1")},
    bad={"--environment": ENVIRONMENTS, "--anchors": input_paths({"anchors.yaml"}),
         "--pairs": st.one_of(garbage_texts, st.sampled_from(["0-0", "0-99", "1-", ","])), "--sigma": number_texts()}))
OPTIMIZE = after("optimize", one_mutation(
    valid={"--environment": "cafeteria_hallway"},
    optional={"--target": st.just("0.2"), "--max-anchors": st.sampled_from(["4", "255"]),
              "--seed": st.sampled_from(["0", str(2 ** 70)]), "--output": st.just(OutputPath("design.yaml")),
              "--max-wait-s": st.just("900")},
    bad={"--environment": ENVIRONMENTS, **{option: number_texts() for option in (
        "--target", "--max-anchors", "--seed", "--max-wait-s")}, "--output": output_paths("design.yaml")}))
# Before the subcommand: a bad --timeout-s, or a subcommand that is none.
BAD_TIMEOUT = st.tuples(short_duration_texts(), st.sampled_from(["evaluate", "optimize"])).map(
    lambda drawn: (["--timeout-s", drawn[0], drawn[1], "--environment", "cafeteria_hallway", "--anchors",
                    InputPath("anchors.yaml")][:5 if drawn[1] == "optimize" else 7], ["--timeout-s", drawn[0]]))
BAD_COMMAND = garbage_texts.filter(lambda text: text not in ("evaluate", "optimize")).map(
    lambda command: ([*TIMEOUT, command, "--environment", "cafeteria_hallway"], ["command", command]))
CLIENT = st.one_of(EVALUATE, OPTIMIZE, BAD_TIMEOUT, BAD_COMMAND)


@settings(max_examples=60, deadline=None)
@given(CLIENT)
def test_malformed_arguments_exit_2_naming_the_problem_never_a_traceback(inputs, case):
    arguments, culprits = case
    with output_directory() as outputs:
        outcome = run_main(main, resolve_arguments(arguments, outputs, inputs))
        assert_follows_the_error_contract(outcome, "placement_client",
                                          [resolve_culprit(c, outputs, inputs) for c in culprits])
        assert outcome.status != 0  # no placement_node answers
        if outcome.status == 1:
            assert "(is placement_node running?)" in outcome.last_error_line
        assert not (outputs / "design.yaml").exists()


def test_the_fuzzed_requests_wait_for_the_absent_node_and_fail_with_status_1(inputs):
    """The valid base of the examples above gets as far as asking placement_node (else the fuzz
    only ever tests refusals)."""
    for command in (["evaluate", "--anchors", InputPath("anchors.yaml")], ["optimize", "--output",
                                                                           OutputPath("design.yaml")]):
        with output_directory() as outputs:
            outcome = run_main(main, resolve_arguments([*TIMEOUT, *command, "--environment", "cafeteria_hallway"],
                                                       outputs, inputs))
            assert outcome.status == 1, outcome.stderr
            assert outcome.stderr.endswith("(is placement_node running?) within 0.05 s\n")
