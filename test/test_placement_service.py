"""placement_node answers EvaluatePlacement and the OptimizePlacement action from another
process over DDS, publishes the result for RViz, refuses bad requests with a reason, and
keeps answering (and stops) while a long optimization runs."""

import math
import signal
import time

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from geometry_msgs.msg import Point
from rclpy.action import ActionClient
from visualization_msgs.msg import MarkerArray

from uwb_common.core.anchors import load_anchors
from uwb_common.ros.qos import LATCHED
from uwb_tdoa_msgs.action import OptimizePlacement
from uwb_tdoa_msgs.msg import Anchor
from uwb_tdoa_msgs.srv import EvaluatePlacement


@pytest.fixture
def placement_node(launch_node, config_dir):
    return launch_node("uwb_placement", "placement_node", params_files=[config_dir / "placement.yaml"])


def call(probe, service_type, name, request, timeout_s=60.0):
    client = probe.node.create_client(service_type, name)
    probe.spin_until(client.service_is_ready, timeout_s=15, what=f"service {name}")
    future = client.call_async(request)
    probe.spin_until(future.done, timeout_s=timeout_s, what=f"the {name} response")
    return future.result()


class OptimizeClient:
    """The probe's client of the optimize_placement action."""

    def __init__(self, probe):
        self.probe = probe
        self.client = ActionClient(probe.node, OptimizePlacement, "optimize_placement")
        self.feedback = []
        probe.spin_until(self.client.server_is_ready, timeout_s=15, what="the optimize_placement action")

    def send(self, goal):
        future = self.client.send_goal_async(goal, feedback_callback=lambda message: self.feedback.append(
            message.feedback))
        self.probe.spin_until(future.done, timeout_s=15, what="the goal's acceptance")
        return future.result()

    def result(self, goal_handle, timeout_s=60.0):
        future = goal_handle.get_result_async()
        self.probe.spin_until(future.done, timeout_s=timeout_s, what="the optimize_placement result")
        return future.result()

    def run(self, goal, timeout_s=60.0):
        return self.result(self.send(goal), timeout_s)


def long_goal():
    """A goal that runs for minutes here (its tables build in a second or two: no obstructions):
    20,000 explicit points in the UTIL arena."""
    points = np.random.default_rng(0).uniform([-3.0, -4.0, 0.5], [4.0, 3.5, 2.5], (20_000, 3))
    return OptimizePlacement.Goal(environment="util_arena", sample_set="explicit",
                                  points=[Point(x=x, y=y, z=z) for x, y, z in points.tolist()])


def anchors_of(path):
    constellation = load_anchors(path)
    return [Anchor(id=i, position=Point(x=x, y=y, z=z)) for i, (x, y, z) in
            zip(constellation.ids, constellation.positions_m.tolist(), strict=True)]


def test_evaluate_answers_with_bounds_and_a_heatmap(placement_node, ros_probe, util_data_dir):
    anchors = anchors_of(util_data_dir / "anchors_0426.yaml")
    request = EvaluatePlacement.Request(environment="util_arena", anchors=anchors, pairs="ring", heatmap=True,
                                        heatmap_resolution=0.25)
    response = call(ros_probe, EvaluatePlacement, "evaluate_placement", request)
    assert response.success, response.message
    assert 0.05 < response.mean_rmse < 0.2 and response.unobservable_points == 0
    assert len(response.rmse) == len(response.points) > 0
    grid = response.heatmap_grid
    assert len(grid.values) == grid.rows * grid.columns > 0
    assert grid.header.frame_id == "map"
    markers = ros_probe.collect(MarkerArray, "placement_markers", LATCHED, count=1, timeout_s=10)[0]
    cells = next(marker for marker in markers.markers if marker.ns == "rmse_heatmap")
    assert len(cells.points) == len(cells.colors) == sum(math.isfinite(v) for v in grid.values)


def test_optimize_answers_with_feedback_and_publishes_markers(placement_node, ros_probe):
    client = OptimizeClient(ros_probe)
    goal = OptimizePlacement.Goal(environment="cafeteria_hallway", target_rmse=0.2, max_anchors=16, seed=3)
    outcome = client.run(goal)
    response = outcome.result
    assert outcome.status == GoalStatus.STATUS_SUCCEEDED and response.success, response.message
    assert client.feedback and client.feedback[-1].stage.endswith("m") and 0 < client.feedback[-1].work_done <= 1
    assert response.target_met and response.mean_rmse <= 0.2 < response.baseline_rmse
    assert len(response.anchors.anchors) == 2 * len(response.pair_first)
    assert response.pairs_tried[-1] == len(response.pair_first)
    assert response.searches_tried[-1] == 10 and 1 <= response.near_best_tried[-1] <= 10
    assert response.floor_rmse < response.mean_rmse <= response.worst_mean_rmse_tried[-1]
    assert client.feedback[-1].workers >= 1 and "searches done" in client.feedback[1].stage
    markers = ros_probe.collect(MarkerArray, "placement_markers", LATCHED, count=1, timeout_s=10)[0]
    assert {"anchors", "anchor_pairs"} <= {marker.ns for marker in markers.markers}


def test_bad_requests_get_a_reason_and_the_node_keeps_serving(placement_node, ros_probe, util_data_dir):
    anchors = anchors_of(util_data_dir / "anchors_0426.yaml")
    unknown = OptimizeClient(ros_probe).run(OptimizePlacement.Goal(environment="moon"))
    assert unknown.status == GoalStatus.STATUS_ABORTED
    assert not unknown.result.success and "unknown environment 'moon'" in unknown.result.message
    empty = call(ros_probe, EvaluatePlacement, "evaluate_placement",
                 EvaluatePlacement.Request(environment="util_arena", anchors=anchors, pairs="ring",
                                           sample_set="explicit"))
    assert not empty.success and "empty sample set" in empty.message
    few = call(ros_probe, EvaluatePlacement, "evaluate_placement",
               EvaluatePlacement.Request(environment="util_arena", anchors=anchors[:3], pairs="ring"))
    assert not few.success and "at least 4" in few.message
    nan_point = call(ros_probe, EvaluatePlacement, "evaluate_placement",
                     EvaluatePlacement.Request(environment="util_arena", anchors=anchors, pairs="ring",
                                               sample_set="explicit", points=[Point(x=math.nan, y=0.0, z=1.0)]))
    assert not nan_point.success and "points[0] has a non-finite coordinate" in nan_point.message
    anchors[2].position.z = math.inf
    inf_anchor = call(ros_probe, EvaluatePlacement, "evaluate_placement",
                      EvaluatePlacement.Request(environment="util_arena", anchors=anchors, pairs="ring"))
    assert not inf_anchor.success and f"anchor {anchors[2].id} has a non-finite position" in inf_anchor.message
    anchors = anchors_of(util_data_dir / "anchors_0426.yaml")
    huge_sigma = call(ros_probe, EvaluatePlacement, "evaluate_placement",
                      EvaluatePlacement.Request(environment="util_arena", anchors=anchors, pairs="ring", sigma=1e300))
    assert not huge_sigma.success and "sigma (the LOS TDOA noise std) must be within" in huge_sigma.message
    good = call(ros_probe, EvaluatePlacement, "evaluate_placement",
                EvaluatePlacement.Request(environment="util_arena", anchors=anchors, pairs="all"))
    assert good.success and math.isfinite(good.mean_rmse)
    assert placement_node.returncode is None


def test_a_goal_for_several_routes_is_met_on_each_and_says_what_each_reached(placement_node, ros_probe):
    goal = OptimizePlacement.Goal(environment="cafeteria_hallway", sample_set="trajectory,cafeteria_loop:2",
                                  target_rmse=0.2, max_anchors=16)
    response = OptimizeClient(ros_probe).run(goal, timeout_s=120).result
    assert response.success and response.target_met, response.message
    assert list(response.sample_sets) == ["trajectory", "cafeteria_loop"]
    assert list(response.sample_set_weights) == pytest.approx([1 / 3, 2 / 3])
    assert max(response.sample_set_mean_rmse) <= 0.2 and "trajectory ×0.333, cafeteria_loop ×0.667" in response.message


def test_a_goal_s_own_budget_ends_its_search_and_the_result_says_so(placement_node, ros_probe):
    goal = OptimizePlacement.Goal(environment="cafeteria_hallway", target_rmse=0.2, max_anchors=16, budget_s=0.5)
    started_s = time.monotonic()
    response = OptimizeClient(ros_probe).run(goal, timeout_s=60).result
    assert response.success and response.budget_exhausted and "the budget ended the search" in response.message
    assert time.monotonic() - started_s < 20.0


def test_bad_parameter_stops_the_node_with_the_reason(launch_node, config_dir):
    node = launch_node("uwb_placement", "placement_node", params_files=[config_dir / "placement.yaml"],
                       parameters={"pair_kind": "triangle"})
    assert node.wait(timeout_s=20) == 2
    assert "parameter 'pair_kind' = 'triangle': choose one of disjoint, ring, all" in node.output()


def test_evaluations_are_answered_while_an_optimization_runs_and_a_cancel_stops_it(
        placement_node, ros_probe, util_data_dir):
    client = OptimizeClient(ros_probe)
    goal_handle = client.send(long_goal())
    assert goal_handle.accepted
    ros_probe.spin_until(lambda: client.feedback, timeout_s=30, what="feedback from the running goal")
    started_s = time.monotonic()
    evaluation = call(ros_probe, EvaluatePlacement, "evaluate_placement", EvaluatePlacement.Request(
        environment="util_arena", anchors=anchors_of(util_data_dir / "anchors_0426.yaml"), pairs="ring"))
    assert evaluation.success and time.monotonic() - started_s < 5.0
    cancelled_at_s = time.monotonic()
    cancel = goal_handle.cancel_goal_async()
    ros_probe.spin_until(cancel.done, timeout_s=5, what="the cancel response")
    outcome = client.result(goal_handle, timeout_s=10)
    assert outcome.status == GoalStatus.STATUS_CANCELED and outcome.result.message == "cancelled"
    assert time.monotonic() - cancelled_at_s < 2.0


def test_a_goal_too_long_for_the_node_is_aborted_with_the_estimate_before_it_starts(launch_node, ros_probe,
                                                                                    config_dir):
    launch_node("uwb_placement", "placement_node", params_files=[config_dir / "placement.yaml"],
                parameters={"max_duration_s": 5.0})
    started_s = time.monotonic()
    outcome = OptimizeClient(ros_probe).run(long_goal(), timeout_s=30)
    assert outcome.status == GoalStatus.STATUS_ABORTED
    assert "would take at least" in outcome.result.message and "more than the 5 s allowed" in outcome.result.message
    assert time.monotonic() - started_s < 10.0


def test_a_goal_too_large_for_the_memory_is_aborted_naming_its_size(launch_node, ros_probe, config_dir):
    launch_node("uwb_placement", "placement_node", params_files=[config_dir / "placement.yaml"],
                parameters={"max_memory_mb": 100})
    outcome = OptimizeClient(ros_probe).run(long_goal(), timeout_s=30)
    assert outcome.status == GoalStatus.STATUS_ABORTED
    assert "20,000 sample points × 618 mounting candidates, more than the 100 MB" in outcome.result.message


@pytest.mark.parametrize("signal_number", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_the_node_stops_within_2_s_of_a_signal_during_an_optimization(placement_node, ros_probe, signal_number):
    client = OptimizeClient(ros_probe)
    client.send(long_goal())
    ros_probe.spin_until(lambda: client.feedback, timeout_s=30, what="feedback from the running goal")
    placement_node.send_signal(signal_number)
    assert placement_node.wait(timeout_s=2.0) == 0
    assert "Traceback" not in placement_node.output()
