"""Properties of the LOS bound that hold for any layout: rigid motions leave it unchanged,
and an extra pair (more information) never raises it."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from uwb_placement.core.bound import evaluate_bound
from uwb_placement.core.pairs import pair_indices, pairs_for

# Layouts that are random yet never degenerate (a tag on an anchor, two anchors on each other
# make the bound singular): anchors jitter by up to 1 m around six spread-out mounting spots,
# tags stay in the middle, at least a metre from every anchor.
MOUNTING_SPOTS_M = np.array(
    [[-5, -5, 0.2], [5, -5, 3.0], [5, 5, 0.2], [-5, 5, 3.0], [0, -6, 1.5], [0, 6, 2.5]], dtype=float
)
jitter = arrays(np.float64, (6, 3), elements=st.floats(-1.0, 1.0, allow_nan=False))
anchor_layouts = jitter.map(lambda offsets: MOUNTING_SPOTS_M + offsets)
points = arrays(np.float64, (4, 3), elements=st.floats(-3.0, 3.0, allow_nan=False)).map(
    lambda tags: tags * [1.0, 1.0, 0.5] + [0.0, 0.0, 1.5]
)
shifts = arrays(np.float64, 3, elements=st.floats(-5.0, 5.0, allow_nan=False))
RING = pair_indices(pairs_for("ring", range(6)), range(6))


@settings(max_examples=60, deadline=None)
@given(anchor_layouts, points, st.floats(0.0, 2 * np.pi), shifts)
def test_rotating_and_shifting_everything_leaves_the_bound_unchanged(util_arena, anchors, tags, yaw, shift):
    rotation = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    before = evaluate_bound(util_arena, tags, anchors, RING, 0.1)
    after = evaluate_bound(util_arena, tags @ rotation.T + shift, anchors @ rotation.T + shift, RING, 0.1)
    confident = before.observable & (before.rmse_m < 100.0)
    np.testing.assert_allclose(after.rmse_m[confident], before.rmse_m[confident], rtol=1e-6)


@settings(max_examples=60, deadline=None)
@given(anchor_layouts, points)
def test_an_extra_pair_never_raises_the_los_bound(util_arena, anchors, tags):
    ring = evaluate_bound(util_arena, tags, anchors, RING, 0.1)
    extended = evaluate_bound(util_arena, tags, anchors, np.vstack((RING, [[0, 3]])), 0.1)
    confident = ring.observable & extended.observable & (ring.rmse_m < 100.0)
    assert (extended.rmse_m[confident] <= ring.rmse_m[confident] * (1 + 1e-6)).all()
