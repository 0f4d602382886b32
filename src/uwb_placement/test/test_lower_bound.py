"""The floor under the objective: no layout of that many pairs goes below it."""

import numpy as np
import pytest

from uwb_placement.core.lower_bound import layout_floor
from uwb_placement.core.mounting import mounting_candidates
from uwb_placement.core.pairs import pair_indices, pairs_for
from uwb_placement.core.placement_model import PlacementModel


@pytest.mark.parametrize("kind", ["disjoint", "ring", "all"])
def test_no_layout_goes_below_the_floor_of_its_pair_count(cafeteria, kind):
    model = PlacementModel(cafeteria, cafeteria.samples("all_routes"), mounting_candidates(cafeteria), 0.1, 5.0)
    rng = np.random.default_rng(0)
    for anchors in (8, 10, 16):
        pairs = pair_indices(pairs_for(kind, range(anchors)), range(anchors))
        floor_m = layout_floor(model, len(pairs))
        for _ in range(20):
            layout = rng.choice(len(model.candidates_m), anchors, replace=False)
            assert model.objective(layout, pairs) >= floor_m


def test_the_floor_falls_with_more_pairs_and_rises_with_the_noise(cafeteria):
    candidates = mounting_candidates(cafeteria)
    quiet, noisy = (PlacementModel(cafeteria, cafeteria.samples(), candidates, sigma_m, 5.0) for sigma_m in (0.1, 0.3))
    assert layout_floor(quiet, 8) < layout_floor(quiet, 5) < layout_floor(noisy, 5)
