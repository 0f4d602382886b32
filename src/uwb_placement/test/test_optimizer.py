"""BCM and the anchor-count search."""

import numpy as np
import pytest

from uwb_placement.core.mounting import mounting_candidates
from uwb_placement.core.optimizer import (
    OptimizerSettings,
    PlacementModel,
    coordinate_descent,
    optimize_placement,
)
from uwb_placement.core.pairs import pair_indices, pairs_for

DISJOINT_8 = pair_indices(pairs_for("disjoint", range(8)), range(8))


@pytest.fixture(scope="module")
def cafeteria_model(cafeteria):
    return PlacementModel(cafeteria, cafeteria.samples(), mounting_candidates(cafeteria), sigma_m=0.1, cap_m=5.0)


def test_incremental_scores_equal_the_objective_recomputed_from_scratch(cafeteria_model):
    layout = np.random.default_rng(1).choice(len(cafeteria_model.candidates_m), 8, replace=False)
    options = np.arange(0, len(cafeteria_model.candidates_m), 37)[:, None]
    scores = cafeteria_model.score_variants(layout, DISJOINT_8, [3], options)
    for option, score in zip(options[:, 0], scores, strict=True):
        moved = layout.copy()
        moved[3] = option
        expected = np.inf if option in np.delete(layout, 3) else cafeteria_model.objective(moved, DISJOINT_8)
        assert score == pytest.approx(expected)


def test_coordinate_descent_never_increases_the_objective(cafeteria_model):
    start = np.random.default_rng(2).choice(len(cafeteria_model.candidates_m), 8, replace=False)
    before = cafeteria_model.objective(start, DISJOINT_8)
    layout, after = coordinate_descent(cafeteria_model, start, DISJOINT_8, OptimizerSettings(max_sweeps=2))
    assert after <= before
    assert after == pytest.approx(cafeteria_model.objective(layout, DISJOINT_8))
    assert len(set(layout.tolist())) == 8


def test_cafeteria_optimization_meets_20_cm_and_beats_corners_and_midpoints(cafeteria):
    result = optimize_placement(cafeteria, cafeteria.samples(), OptimizerSettings(target_rmse_m=0.20))
    assert result.target_met and result.objective_m <= 0.20
    assert result.objective_m < result.baseline_objective_m
    assert result.history[-1].pairs == len(result.pairs)
    assert cafeteria.in_rooms(result.positions_m, 1e-6).all()


def test_same_seed_gives_the_same_layout(util_arena):
    settings = OptimizerSettings(pair_kind="ring", target_rmse_m=1.0, restarts=1, seed=5)
    samples = util_arena.samples("flight_volume_corners")
    first = optimize_placement(util_arena, samples, settings)
    second = optimize_placement(util_arena, samples, settings)
    np.testing.assert_array_equal(first.positions_m, second.positions_m)


def test_unreachable_target_is_reported_with_the_best_bound(util_arena):
    settings = OptimizerSettings(pair_kind="ring", target_rmse_m=0.001, max_anchors=5, restarts=0)
    result = optimize_placement(util_arena, util_arena.samples("flight_volume_corners"), settings)
    assert not result.target_met
    assert [step.anchors for step in result.history] == [4, 5]
    assert result.objective_m == pytest.approx(result.history[-1].objective_m)


def test_progress_is_reported_after_every_step_with_the_work_done(util_arena):
    reports = []
    settings = OptimizerSettings(pair_kind="ring", target_rmse_m=1.0, restarts=0)
    optimize_placement(util_arena, util_arena.samples("flight_volume_corners"), settings, progress=reports.append)
    assert [report.event for report in reports][:2] == ["start", "step"] and reports[-1].event == "count"
    assert "mean bound" in reports[-1].describe()
    terms = [report.terms_done for report in reports]
    assert terms == sorted(terms) and terms[-1] > 0


def test_a_checkpoint_that_raises_stops_the_run(util_arena):
    class RunStoppedError(Exception):
        pass

    calls = []

    def checkpoint():
        calls.append(None)
        if len(calls) == 5:
            raise RunStoppedError

    with pytest.raises(RunStoppedError):
        optimize_placement(util_arena, util_arena.samples(), OptimizerSettings(), checkpoint=checkpoint)
    assert len(calls) == 5


def test_blocked_link_tables_equal_the_tables_built_at_once(cafeteria, cafeteria_model, monkeypatch):
    monkeypatch.setattr("uwb_placement.core.optimizer._BUILD_BLOCK_LINKS", 1000)
    blocked = PlacementModel(cafeteria, cafeteria.samples(), mounting_candidates(cafeteria), 0.1, 5.0)
    np.testing.assert_array_equal(blocked.units, cafeteria_model.units)
    np.testing.assert_array_equal(blocked.tag_links.blocked, cafeteria_model.tag_links.blocked)
    # The obstruction sums are float32 products, rounded as BLAS blocks them.
    np.testing.assert_allclose(blocked.tag_links.excess_delay_m, cafeteria_model.tag_links.excess_delay_m, rtol=1e-6)
    np.testing.assert_allclose(blocked.tag_links.variance_m2, cafeteria_model.tag_links.variance_m2, rtol=1e-6)


def test_max_anchors_below_four_pairs_is_refused():
    with pytest.raises(ValueError, match="below the minimum of 8 anchors"):
        OptimizerSettings(pair_kind="disjoint", max_anchors=6)


@pytest.mark.parametrize(
    ("settings", "message"),
    [({"target_rmse_m": 0.0}, "target_rmse_m must be a finite number > 0"),
     ({"sigma_m": 1e300}, r"sigma \(the LOS TDOA noise std\) must be within"),
     ({"max_anchors": 300}, "exceeds the 256 anchor ids"),
     ({"restarts": -1}, "restarts must be ≥ 0"), ({"pair_kind": "0-1"}, "pair kind must be one of"),
     ({"min_anchors": 9}, "min_anchors 9 is odd"), ({"seed": -1}, "seed must be ≥ 0, got -1"),
     ({"min_anchors": 20, "max_anchors": 16}, r"below the minimum of 20 anchors \(min_anchors 20\)")],
)
def test_unusable_settings_are_refused_with_a_reason(settings, message):
    with pytest.raises(ValueError, match=message):
        OptimizerSettings(**settings)
