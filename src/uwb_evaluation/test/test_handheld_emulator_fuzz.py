"""`handheld_emulator` under malformed arguments (hypothesis), in this process: exit 0, 1 or 2,
never a traceback; on 2 the last stderr line names the option or value that was wrong. No
driver ever connects, so a run the fuzzer leaves valid opens its ports, waits 0.05 s for the
drivers and fails (exit 1) instead of walking a route in real time."""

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
    short_duration_texts,
)
from uwb_evaluation.ros.handheld_emulator import main

CAFETERIA_CORNERS_M = [(0.2, 0.2), (11.8, 0.2), (11.8, 9.8), (0.2, 9.8)]
# Two rings of four in the cafeteria (low and high, so the vertical is observable) and two in the hallway.
DESIGN = "frame_id: map\nanchors:\n" + "".join(
    f"  - {{id: {anchor_id}, position: [{x}, {y}, {z}]}}\n" for anchor_id, (x, y, z) in enumerate(
        [(x, y, z) for z in (0.3, 2.8) for x, y in CAFETERIA_CORNERS_M] + [(20.0, 4.2, 2.8), (27.3, 5.8, 0.3)]))
ROUTES = ("trajectory", "cafeteria_loop", "hallway_out_and_back", "counter_to_hallway", "cafeteria_west")
INPUT_NAMES = ("cafeteria_hallway.yaml", "util_arena.yaml", "design.yaml", "util_anchors.yaml")


@pytest.fixture(scope="module")
def inputs(tmp_path_factory, config_dir):
    return files_in(tmp_path_factory.mktemp("handheld_emulator_inputs"), {
        **BROKEN_INPUTS, "design.yaml": DESIGN,
        "util_anchors.yaml": (config_dir / "anchors" / "util_0426.yaml").read_text(),
        "cafeteria_hallway.yaml": (config_dir / "environments" / "cafeteria_hallway.yaml").read_text(),
        "util_arena.yaml": (config_dir / "environments" / "util_arena.yaml").read_text()})


def not_an_option(text: str) -> bool:
    return not text.startswith("-")


EMULATOR = one_mutation(
    valid={"--environment": InputPath("cafeteria_hallway.yaml"), "--anchors": InputPath("design.yaml"),
           "--link": OutputPath("lps_{index}"), "--wait-timeout-s": "0.05"},
    optional={"--route": st.sampled_from(ROUTES), "--truth": st.just(OutputPath("truth_{index}.jsonl")),
              "--imu-rate-hz": st.sampled_from(["10", "420"]), "--imu-frame-id": garbage_texts.filter(not_an_option),
              "--hold-s": st.sampled_from(["0", "5"]), "--speed-m-s": st.sampled_from(["1", "3"]),
              "--range-noise-m": st.sampled_from(["0", "0.07"]), "--seed": st.sampled_from(["0", "7", str(2 ** 70)])},
    bad={"--environment": input_paths(INPUT_NAMES), "--anchors": input_paths(INPUT_NAMES),
         "--route": st.one_of(garbage_texts, st.sampled_from(["floor", "TRAJECTORY", "{index}"])),
         "--link": output_paths("lps_{index}"), "--truth": output_paths("truth_{index}.jsonl"),
         **{option: number_texts() for option in ("--imu-rate-hz", "--hold-s", "--speed-m-s", "--range-noise-m",
                                                  "--seed", "--lever-arm-m")},
         "--wait-timeout-s": short_duration_texts()},
    required=("--environment", "--anchors", "--link"),  # left out, --wait-timeout-s would be 30 s
)


def case(*arguments, culprits=()):
    """An explicit example: valid arguments, then `arguments` (argparse keeps an option's last)."""
    return ["--environment", InputPath("cafeteria_hallway.yaml"), "--anchors", InputPath("design.yaml"),
            "--link", OutputPath("lps_{index}"), "--wait-timeout-s", "0.05", *arguments], list(culprits)


@settings(max_examples=50, deadline=None)
@given(EMULATOR)
@example(case("--route", "trajectory", "--route", "cafeteria_loop", "--lever-arm-m", "0", "0.1", "-0.05"))
def test_malformed_arguments_exit_2_naming_the_problem_never_a_traceback(inputs, case):
    arguments, culprits = case
    with output_directory() as outputs:
        outcome = run_main(main, resolve_arguments(arguments, outputs, inputs))
        assert_follows_the_error_contract(outcome, "handheld_emulator",
                                          [resolve_culprit(c, outputs, inputs) for c in culprits])
        assert outcome.status != 0  # no driver came: no route was walked
        if outcome.status == 1:
            assert "no driver in binary mode, or no IMU or TDOA subscriber, after " in outcome.stderr
        assert not list(outputs.glob("lps_*"))  # the ports are gone again (or never came)


def test_the_fuzzed_emulation_opens_its_ports_and_fails_without_drivers_with_status_1(inputs):
    """The valid base of the examples above gets as far as waiting for the drivers (else the fuzz
    only ever tests refusals)."""
    arguments, _ = case("--route", "trajectory", "--route", "cafeteria_loop")
    with output_directory() as outputs:
        outcome = run_main(main, resolve_arguments(arguments, outputs, inputs))
        assert outcome.status == 1, outcome.stderr
        assert outcome.stdout == f"ready agent_0 {outputs / 'lps_0'}\nready agent_1 {outputs / 'lps_1'}\n"
        assert outcome.stderr.endswith("after 0.05 s for agent_0, agent_1\n")
