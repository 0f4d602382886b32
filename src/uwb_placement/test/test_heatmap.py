"""Heatmaps: masked cells, unobservable cells, values equal to the bound, the PNG."""

import numpy as np
import pytest

from uwb_common.core.anchors import load_anchors
from uwb_placement.core.bound import evaluate_bound
from uwb_placement.core.heatmap import compute_heatmap, render_heatmap_png
from uwb_placement.core.pairs import pair_indices, pairs_for


@pytest.fixture(scope="module")
def util_layout(util_data_dir):
    constellation = load_anchors(util_data_dir / "anchors_0426.yaml")
    return constellation, pair_indices(pairs_for("ring", constellation.ids), constellation.ids)


def test_heatmap_cells_hold_the_bound_at_their_centres(util_arena, util_layout):
    constellation, pairs = util_layout
    heatmap = compute_heatmap(util_arena, constellation.positions_m, pairs, 0.1, 1.5, 0.5)
    row, column = 3, 5
    centre = np.array([[heatmap.origin_xy_m[0] + 2.75, heatmap.origin_xy_m[1] + 1.75, 1.5]])
    expected = evaluate_bound(util_arena, centre, constellation.positions_m, pairs, 0.1).rmse_m[0]
    assert heatmap.rmse_m[row, column] == pytest.approx(expected)
    assert heatmap.rmse_m.shape == (17, 16)  # 8.6 m × 8.0 m at 0.5 m


def test_obstacle_and_outside_cells_are_masked(cafeteria, util_layout):
    anchors = np.array([[0.1, 0.1, 0.3], [11.9, 0.1, 2.8], [11.9, 9.9, 0.3], [0.1, 9.9, 2.8],
                        [27.4, 4.1, 0.3], [27.4, 5.9, 2.8], [20.0, 4.1, 2.8], [20.0, 5.9, 0.3]])
    pairs = pair_indices(pairs_for("disjoint", range(8)), range(8))
    heatmap = compute_heatmap(cafeteria, anchors, pairs, 0.1, 0.5, 0.25)
    cell_of = lambda x, y: (int((y - heatmap.origin_xy_m[1]) / 0.25), int((x - heatmap.origin_xy_m[0]) / 0.25))  # noqa: E731
    assert np.isnan(heatmap.rmse_m[cell_of(5.0, 6.7)])  # inside the counter
    assert np.isnan(heatmap.rmse_m[cell_of(20.0, 1.0)])  # beside the hallway, outside every room
    assert np.isfinite(heatmap.rmse_m[cell_of(6.0, 5.0)])


def test_unobservable_cells_are_marked_infinite(util_arena):
    flat = np.array([[-3.0, -4.0, 1.5], [4.0, -4.0, 1.5], [4.0, 3.5, 1.5], [-3.0, 3.5, 1.5]])
    pairs = pair_indices(pairs_for("ring", range(4)), range(4))
    heatmap = compute_heatmap(util_arena, flat, pairs, 0.1, 1.5, 0.5)
    assert heatmap.summary()["unobservable_cells"] == heatmap.summary()["free_cells"]


def test_png_is_written(tmp_path, util_arena, util_layout):
    constellation, pairs = util_layout
    heatmap = compute_heatmap(util_arena, constellation.positions_m, pairs, 0.1, 1.5, 0.25)
    path = tmp_path / "heatmap.png"
    render_heatmap_png(heatmap, util_arena, constellation.positions_m, constellation.ids, pairs, path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
