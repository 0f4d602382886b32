"""placement_node's evaluate_placement under malformed requests (hypothesis): every request is
answered within the timeout, success = false with a reason that is not an "internal error" or
success = true with a result, and the node keeps running and answers a valid request after.
One node serves every example of the test (module-scoped, so hypothesis reuses it legitimately)."""

import math
import pathlib

import pytest
from geometry_msgs.msg import Point
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from uwb_common.core.anchors import load_anchors
from uwb_common.core.ros_environment import require_loopback
from uwb_common.testing import NodeProcess, RosProbe
from uwb_tdoa_msgs.msg import Anchor
from uwb_tdoa_msgs.srv import EvaluatePlacement

ANSWER_TIMEOUT_S = 20.0  # the largest heatmap a request may ask for takes a few seconds
UTIL_ANCHORS = load_anchors(pathlib.Path(__file__).resolve().parents[1] / "config" / "anchors" / "util_0426.yaml")


@pytest.fixture(scope="module")
def placement_node(tmp_path_factory, config_dir):
    require_loopback()
    node = NodeProcess("uwb_placement", "placement_node", tmp_path_factory.mktemp("placement_fuzz") / "node.log",
                       params_files=[config_dir / "placement.yaml"])
    yield node
    node.stop()


@pytest.fixture(scope="module")
def client(placement_node):
    probe = RosProbe()
    service = probe.node.create_client(EvaluatePlacement, "evaluate_placement")
    probe.spin_until(service.service_is_ready, 20.0, "service evaluate_placement")
    yield probe, service
    probe.close()


def call(client, node, request):
    probe, service = client
    future = service.call_async(request)
    probe.spin_until(lambda: future.done() or node.returncode is not None, ANSWER_TIMEOUT_S,
                     "the evaluate_placement response")
    assert node.returncode is None, f"placement_node died ({node.returncode}):\n{node.output()[-3000:]}"
    return future.result()


any_float = st.one_of(st.floats(), st.sampled_from([0.0, -0.0, 1e-300, 5e-324, 1e300, -1e300, 1e-3, 1.5]))
coordinates = st.one_of(st.floats(-20.0, 20.0), any_float)
points = st.builds(Point, x=coordinates, y=coordinates, z=coordinates)
text = st.text(st.characters(exclude_categories=("Cs",)), max_size=30)
ENVIRONMENTS = st.one_of(text, st.sampled_from(
    ["util_arena", "cafeteria_hallway", "staircase", "util_arena.yaml", "", " ", "moon", "/", "/etc/passwd",
     "../../../../etc/passwd", "package://", "package://no_such_package/x.yaml",
     "package://uwb_placement/config/environments/util_arena.yaml", "package://uwb_placement", "util_arena\x00"]))
PAIRS = st.one_of(text, st.sampled_from(["ring", "all", "disjoint", "", "0-1,2-3", "0-0", "0-300", "0-1,0-1", "a-b"]))
SAMPLE_SETS = st.one_of(text, st.sampled_from(["", "explicit", "flight_space", " explicit "]))


def util_anchors() -> list[Anchor]:
    return [Anchor(id=i, position=Point(x=x, y=y, z=z))
            for i, (x, y, z) in zip(UTIL_ANCHORS.ids, UTIL_ANCHORS.positions_m.tolist(), strict=True)]


@st.composite
def anchor_lists(draw):
    """The UTIL anchors with some ids or positions broken, random anchors, or far too many."""
    kind = draw(st.sampled_from(["util", "random", "oversized"]))
    if kind == "oversized":  # more anchors than there are uint8 ids: some id repeats
        count = draw(st.integers(257, 3000))
        return [Anchor(id=k % 256, position=Point(x=float(k), y=0.0, z=1.0)) for k in range(count)]
    if kind == "random":
        return draw(st.lists(st.builds(Anchor, id=st.integers(0, 255), position=points), max_size=12))
    anchors = util_anchors()
    for _ in range(draw(st.integers(0, 2))):
        k = draw(st.integers(0, len(anchors) - 1))
        if draw(st.booleans()):
            anchors[k].id = draw(st.integers(0, 255))
        else:
            anchors[k].position = draw(points)
    return anchors[:draw(st.integers(0, len(anchors)))] if draw(st.booleans()) else anchors


FIELDS = {
    "environment": ENVIRONMENTS,
    "anchors": anchor_lists(),
    "pairs": PAIRS,
    "sigma": st.one_of(any_float, st.floats(0.01, 1.0)),
    "sample_set": SAMPLE_SETS,
    "points": st.one_of(st.lists(points, max_size=20),
                        st.lists(st.just(Point(x=0.5, y=0.5, z=1.0)), min_size=1000, max_size=5000)),
    "heatmap": st.booleans(),
    "heatmap_height": st.one_of(st.floats(0.0, 3.0), any_float),
    "heatmap_resolution": st.one_of(st.sampled_from([0.0, 0.05, 0.25, 1.0, 1e-4, 5e-324]), any_float),
}


@st.composite
def requests(draw):
    """A valid request with one to three fields malformed (so that the checks after the first
    are reached too)."""
    request = EvaluatePlacement.Request(environment="util_arena", pairs="ring", anchors=util_anchors())
    for field in draw(st.lists(st.sampled_from(sorted(FIELDS)), min_size=1, max_size=3, unique=True)):
        setattr(request, field, draw(FIELDS[field]))
    return request


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(requests())
# A heatmap cell of 5e-324 m made the grid's size overflow (OverflowError): answered as an
# "internal error" instead of the reason.
@example(EvaluatePlacement.Request(environment="util_arena", pairs="ring", anchors=util_anchors(), heatmap=True,
                                   heatmap_resolution=5e-324))
def test_malformed_requests_are_answered_with_a_reason(placement_node, client, request):
    response = call(client, placement_node, request)
    assert response.message.strip(), "an answer without a message"
    assert "internal error" not in response.message, response.message
    if response.success:
        assert len(response.rmse) == len(response.points) > 0


def test_a_nan_sigma_is_refused_not_replaced_by_the_nodes(placement_node, client):
    """Only sigma ≤ 0 means the node's sigma_m; NaN was answered as if it were 0.1."""
    response = call(client, placement_node, EvaluatePlacement.Request(
        environment="util_arena", pairs="ring", anchors=util_anchors(), sigma=math.nan))
    assert not response.success and "sigma" in response.message


def test_the_node_still_answers_a_valid_request_after_the_malformed_ones(placement_node, client):
    good = call(client, placement_node, EvaluatePlacement.Request(environment="util_arena", pairs="ring",
                                                                  anchors=util_anchors()))
    assert good.success and math.isfinite(good.mean_rmse), good.message
    assert placement_node.returncode is None
