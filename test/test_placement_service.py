"""placement_node answers EvaluatePlacement and OptimizePlacement from another process over
DDS, publishes the result for RViz, and refuses bad requests with a reason."""

import math

import pytest
from geometry_msgs.msg import Point
from visualization_msgs.msg import MarkerArray

from uwb_common.core.anchors import load_anchors
from uwb_common.ros.qos import LATCHED
from uwb_tdoa_msgs.msg import Anchor
from uwb_tdoa_msgs.srv import EvaluatePlacement, OptimizePlacement


@pytest.fixture
def placement_node(launch_node, config_dir):
    return launch_node("uwb_placement", "placement_node", params_files=[config_dir / "placement.yaml"])


def call(probe, service_type, name, request, timeout_s=60.0):
    client = probe.node.create_client(service_type, name)
    probe.spin_until(client.service_is_ready, timeout_s=15, what=f"service {name}")
    future = client.call_async(request)
    probe.spin_until(future.done, timeout_s=timeout_s, what=f"the {name} response")
    return future.result()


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


def test_optimize_answers_and_publishes_markers(placement_node, ros_probe):
    request = OptimizePlacement.Request(environment="cafeteria_hallway", target_rmse=0.2, max_anchors=16, seed=3)
    response = call(ros_probe, OptimizePlacement, "optimize_placement", request)
    assert response.success, response.message
    assert response.target_met and response.mean_rmse <= 0.2 < response.baseline_rmse
    assert len(response.anchors.anchors) == 2 * len(response.pair_first)
    assert response.pairs_tried[-1] == len(response.pair_first)
    markers = ros_probe.collect(MarkerArray, "placement_markers", LATCHED, count=1, timeout_s=10)[0]
    assert {"anchors", "anchor_pairs"} <= {marker.ns for marker in markers.markers}


def test_bad_requests_get_a_reason_and_the_node_keeps_serving(placement_node, ros_probe, util_data_dir):
    anchors = anchors_of(util_data_dir / "anchors_0426.yaml")
    unknown = call(ros_probe, OptimizePlacement, "optimize_placement", OptimizePlacement.Request(environment="moon"))
    assert not unknown.success and "unknown environment 'moon'" in unknown.message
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


def test_bad_parameter_stops_the_node_with_the_reason(launch_node, config_dir):
    node = launch_node("uwb_placement", "placement_node", params_files=[config_dir / "placement.yaml"],
                       parameters={"pair_kind": "triangle"})
    assert node.wait(timeout_s=20) == 2
    assert "parameter 'pair_kind' = 'triangle': must be one of disjoint, ring, all" in node.output()
