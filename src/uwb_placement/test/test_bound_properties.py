"""Properties of the LOS bound that hold for any layout: rigid motions leave it unchanged,
and an extra pair (more information) never raises it."""

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from uwb_placement.core.bound import evaluate_bound
from uwb_placement.core.pairs import pair_indices, pairs_for

coordinates = st.floats(-5.0, 5.0, allow_nan=False)
anchor_layouts = arrays(np.float64, (6, 3), elements=coordinates)
points = arrays(np.float64, (4, 3), elements=coordinates)
RING = pair_indices(pairs_for("ring", range(6)), range(6))


def well_separated(anchors, tags) -> bool:
    """No tag on an anchor and no two anchors on each other (the bound is singular there)."""
    tag_distances = np.linalg.norm(tags[:, None] - anchors[None], axis=2)
    anchor_distances = np.linalg.norm(anchors[:, None] - anchors[None], axis=2)[np.triu_indices(6, 1)]
    return tag_distances.min() > 0.5 and anchor_distances.min() > 0.5


@settings(max_examples=60, deadline=None)
@given(anchor_layouts, points, st.floats(0.0, 2 * np.pi), arrays(np.float64, 3, elements=coordinates))
def test_rotating_and_shifting_everything_leaves_the_bound_unchanged(util_arena, anchors, tags, yaw, shift):
    assume(well_separated(anchors, tags))
    rotation = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    before = evaluate_bound(util_arena, tags, anchors, RING, 0.1)
    after = evaluate_bound(util_arena, tags @ rotation.T + shift, anchors @ rotation.T + shift, RING, 0.1)
    confident = before.observable & (before.rmse_m < 100.0)
    np.testing.assert_allclose(after.rmse_m[confident], before.rmse_m[confident], rtol=1e-6)


@settings(max_examples=60, deadline=None)
@given(anchor_layouts, points)
def test_an_extra_pair_never_raises_the_los_bound(util_arena, anchors, tags):
    assume(well_separated(anchors, tags))
    ring = evaluate_bound(util_arena, tags, anchors, RING, 0.1)
    extended = evaluate_bound(util_arena, tags, anchors, np.vstack((RING, [[0, 3]])), 0.1)
    confident = ring.observable & extended.observable & (ring.rmse_m < 100.0)
    assert (extended.rmse_m[confident] <= ring.rmse_m[confident] * (1 + 1e-6)).all()
