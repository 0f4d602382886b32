"""placement_node's optimize_placement action under malformed goals (hypothesis): every goal
ends (succeeded, or aborted with a reason that is not an "internal error") within the
timeout, and the node keeps running and serves a valid goal after. One node serves every
example (module-scoped, so hypothesis reuses it legitimately); its max_duration_s keeps a goal
that would run long from starting at all and caps the budget of those that start (a goal that
runs to it takes that long: the 25 examples get a test timeout of their own)."""

import math

import pytest
from action_msgs.msg import GoalStatus
from geometry_msgs.msg import Point
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.action import ActionClient

from uwb_common.core.ros_environment import require_loopback
from uwb_common.processes import write_params_file
from uwb_common.testing import NodeProcess, RosProbe
from uwb_tdoa_msgs.action import OptimizePlacement

MAX_DURATION_S = 8.0
RESULT_TIMEOUT_S = 60.0
EXAMPLES = 25
# A quick goal: the arena's nine flight-volume corners, ring pairs, at most 8 anchors.
QUICK = {"environment": "util_arena", "sample_set": "flight_volume_corners", "pairs": "ring", "max_anchors": 8}


@pytest.fixture(scope="module")
def placement_node(tmp_path_factory, config_dir):
    require_loopback()
    directory = tmp_path_factory.mktemp("placement_action_fuzz")
    limits = write_params_file(directory / "limits.yaml", {"max_duration_s": MAX_DURATION_S}, "/**/placement_node")
    node = NodeProcess("uwb_placement", "placement_node", directory / "node.log",
                       params_files=[config_dir / "placement.yaml", limits])
    yield node
    node.stop()


@pytest.fixture(scope="module")
def client(placement_node):
    probe = RosProbe()
    action = ActionClient(probe.node, OptimizePlacement, "optimize_placement")
    probe.spin_until(action.server_is_ready, 20.0, "the optimize_placement action")
    yield probe, action
    probe.close()


def run_goal(client, node, goal):
    probe, action = client
    sent = action.send_goal_async(goal)
    probe.spin_until(lambda: sent.done() or node.returncode is not None, 20.0, "the goal's acceptance")
    assert node.returncode is None, f"placement_node died ({node.returncode}):\n{node.output()[-3000:]}"
    assert sent.result().accepted
    finished = sent.result().get_result_async()
    probe.spin_until(lambda: finished.done() or node.returncode is not None, RESULT_TIMEOUT_S, "the goal's result")
    assert node.returncode is None, f"placement_node died ({node.returncode}):\n{node.output()[-3000:]}"
    return finished.result()


any_float = st.one_of(st.floats(), st.sampled_from([0.0, -0.0, 1e-300, 5e-324, 1e300, -1e300, 1e-3, 0.2]))
coordinates = st.one_of(st.floats(-20.0, 20.0), any_float)
text = st.text(st.characters(exclude_categories=("Cs",)), max_size=30)
FIELDS = {
    "environment": st.one_of(text, st.sampled_from(["", "moon", "/etc/passwd", "package://", "staircase",
                                                    "package://no_such_package/x.yaml"])),
    "sample_set": st.one_of(text, st.sampled_from(["", "explicit", "flight_space", "nowhere"])),
    "points": st.lists(st.builds(Point, x=coordinates, y=coordinates, z=coordinates), max_size=20),
    "pairs": st.one_of(text, st.sampled_from(["", "ring", "all", "disjoint", "0-1,2-3", "triangle"])),
    "target_rmse": any_float,
    "min_anchors": st.one_of(st.integers(0, 65535), st.sampled_from([0, 1, 3, 4, 5, 9, 300])),
    "max_anchors": st.one_of(st.integers(0, 65535), st.sampled_from([0, 3, 4, 7, 8, 257, 65535])),
    "seed": st.integers(-(2**31), 2**31 - 1),
    "heatmap": st.booleans(),
    "heatmap_height": any_float,
    "heatmap_resolution": st.one_of(st.sampled_from([0.0, 0.25, 1.0, 1e-4, 5e-324]), any_float),
}


@st.composite
def goals(draw):
    """A quick valid goal with one to three fields malformed."""
    goal = OptimizePlacement.Goal(**QUICK)
    for field in draw(st.lists(st.sampled_from(sorted(FIELDS)), min_size=1, max_size=3, unique=True)):
        setattr(goal, field, draw(FIELDS[field]))
    return goal


@pytest.mark.timeout(EXAMPLES * RESULT_TIMEOUT_S)
@settings(max_examples=EXAMPLES, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(goals())
def test_malformed_goals_end_with_a_reason(placement_node, client, goal):
    outcome = run_goal(client, placement_node, goal)
    assert outcome.status in (GoalStatus.STATUS_SUCCEEDED, GoalStatus.STATUS_ABORTED), outcome.status
    assert outcome.result.message.strip(), "a result without a message"
    assert "internal error" not in outcome.result.message, outcome.result.message
    assert outcome.result.success == (outcome.status == GoalStatus.STATUS_SUCCEEDED)


def test_a_negative_seed_is_refused_naming_it(placement_node, client):
    """It reached numpy's generator, whose refusal named no field."""
    outcome = run_goal(client, placement_node, OptimizePlacement.Goal(**QUICK, seed=-5))
    assert outcome.status == GoalStatus.STATUS_ABORTED and "seed must be ≥ 0, got -5" in outcome.result.message


def test_the_node_still_serves_a_valid_goal_after_the_malformed_ones(placement_node, client):
    outcome = run_goal(client, placement_node, OptimizePlacement.Goal(**QUICK, target_rmse=1.0))
    assert outcome.status == GoalStatus.STATUS_SUCCEEDED, outcome.result.message
    assert math.isfinite(outcome.result.mean_rmse) and placement_node.returncode is None
