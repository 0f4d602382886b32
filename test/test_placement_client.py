"""placement_client, the README's example of a planner calling placement_node, works against the
real node: a bound for a layout, a layout for a target written as an anchors file, and a clear
failure when no node answers; an evaluation whose first answer is lost is asked for again."""

import subprocess

import pytest

from uwb_common.core.anchors import load_anchors
from uwb_common.processes import executable_path


@pytest.fixture
def placement_node(launch_node, config_dir):
    return launch_node("uwb_placement", "placement_node", params_files=[config_dir / "placement.yaml"])


def run_client(*arguments, timeout_s=120):
    return subprocess.run([str(executable_path("uwb_placement", "placement_client")), *map(str, arguments)],
                          capture_output=True, text=True, timeout=timeout_s)


def test_evaluate_prints_the_bound_of_a_layout(placement_node, util_data_dir):
    result = run_client("evaluate", "--environment", "util_arena", "--anchors", util_data_dir / "anchors_0426.yaml",
                        "--pairs", "ring")
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("mean bound 0.") and "0 unobservable" in result.stdout


def test_optimize_writes_the_layout_as_an_anchors_file(placement_node, tmp_path):
    output = tmp_path / "designed.yaml"
    result = run_client("optimize", "--environment", "cafeteria_hallway", "--target", "0.2", "--output", output)
    assert result.returncode == 0, result.stderr
    assert "1 of 9 searches done" in result.stdout  # the goal's feedback is shown
    assert "meets the 0.20 m target" in result.stdout
    assert len(load_anchors(output).ids) >= 8


def test_without_a_placement_node_it_fails_in_one_line(util_data_dir):
    result = run_client("--timeout-s", "1", "evaluate", "--environment", "util_arena", "--anchors",
                        util_data_dir / "anchors_0426.yaml", timeout_s=30)
    assert result.returncode == 1
    assert result.stderr.strip() == ("placement_client: no answer from evaluate_placement (is placement_node "
                                     "running?) within 1 s")


def test_a_lost_answer_is_asked_for_again_after_the_timeout(start_peer, util_data_dir):
    start_peer("evaluate_loses_first_answer")
    # The timeout covers the discovery too (a second or more on a loaded machine).
    result = run_client("--timeout-s", "5", "evaluate", "--environment", "util_arena", "--anchors",
                        util_data_dir / "anchors_0426.yaml", timeout_s=30)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("mean bound 0.500 m")
