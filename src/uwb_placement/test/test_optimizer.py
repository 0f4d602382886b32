"""The objective's scoring, the searches and the anchor-count search."""

import pickle
import time
from dataclasses import replace

import numpy as np
import pytest

from uwb_placement.core.mounting import mounting_candidates
from uwb_placement.core.optimizer import OptimizerSettings, optimize_placement
from uwb_placement.core.pairs import pair_indices, pairs_for
from uwb_placement.core.placement_model import PlacementModel
from uwb_placement.core.search import SearchSettings, coordinate_descent, search

DISJOINT_8 = pair_indices(pairs_for("disjoint", range(8)), range(8))
RING_6 = pair_indices(pairs_for("ring", range(6)), range(6))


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


@pytest.mark.parametrize(("pairs", "moving"), [(DISJOINT_8, [2, 3]), (DISJOINT_8, [0, 5]), (RING_6, [1, 4])])
def test_scores_of_moves_of_several_anchors_equal_the_objective_recomputed(cafeteria_model, pairs, moving):
    rng = np.random.default_rng(3)
    layout = rng.choice(len(cafeteria_model.candidates_m), pairs.max() + 1, replace=False)
    options = rng.integers(0, len(cafeteria_model.candidates_m), (40, len(moving)))
    options[0] = options[0, 0]  # two anchors on one candidate
    scores = cafeteria_model.score_variants(layout, pairs, moving, options)
    assert scores[0] == np.inf
    for option, score in zip(options[1:], scores[1:], strict=True):
        moved = layout.copy()
        moved[moving] = option
        reused = len(set(moved.tolist())) < len(moved)
        assert score == (np.inf if reused else pytest.approx(cafeteria_model.objective(moved, pairs), rel=1e-12))


def test_coordinate_descent_never_increases_the_objective(cafeteria_model):
    start = np.random.default_rng(2).choice(len(cafeteria_model.candidates_m), 8, replace=False)
    before = cafeteria_model.objective(start, DISJOINT_8)
    layout, after = coordinate_descent(cafeteria_model, start, DISJOINT_8, SearchSettings(max_sweeps=2))
    assert after <= before
    assert after == pytest.approx(cafeteria_model.objective(layout, DISJOINT_8))
    assert len(set(layout.tolist())) == 8


def test_a_search_goes_on_past_the_layout_where_bcm_stops(cafeteria_model):
    start = np.random.default_rng(4).choice(len(cafeteria_model.candidates_m), 8, replace=False)
    _, descent_m = coordinate_descent(cafeteria_model, start, DISJOINT_8, SearchSettings())
    outcome = search(cafeteria_model, start, DISJOINT_8, SearchSettings(), np.random.default_rng(0))
    assert outcome.objective_m < descent_m and outcome.descents > 1 and not outcome.cut_short
    assert outcome.objective_m == pytest.approx(cafeteria_model.objective(outcome.layout, DISJOINT_8))


def test_a_search_past_its_deadline_ends_with_its_best_so_far(cafeteria_model):
    start = np.random.default_rng(5).choice(len(cafeteria_model.candidates_m), 8, replace=False)
    started_s = time.monotonic()
    outcome = search(cafeteria_model, start, DISJOINT_8, SearchSettings(patience=1000), np.random.default_rng(0),
                     deadline_s=started_s + 0.3)
    assert outcome.cut_short and time.monotonic() - started_s < 1.0
    assert outcome.objective_m <= cafeteria_model.objective(start, DISJOINT_8)


def test_cafeteria_optimization_meets_20_cm_and_beats_corners_and_midpoints(cafeteria):
    result = optimize_placement(cafeteria, cafeteria.samples(), OptimizerSettings(target_rmse_m=0.20, restarts=2))
    assert result.target_met and result.objective_m <= 0.20
    assert result.objective_m < result.baseline_objective_m
    assert result.history[-1].pairs == len(result.pairs)
    assert cafeteria.in_rooms(result.positions_m, 1e-6).all()


def test_same_seed_gives_the_same_layout_on_one_worker_or_two(util_arena):
    settings = OptimizerSettings(pair_kind="ring", target_rmse_m=1.0, restarts=3, seed=5, workers=1)
    samples = util_arena.samples("flight_volume_corners")
    first = optimize_placement(util_arena, samples, settings)
    second = optimize_placement(util_arena, samples, settings)
    on_two = optimize_placement(util_arena, samples, replace(settings, workers=2))
    np.testing.assert_array_equal(first.positions_m, second.positions_m)
    np.testing.assert_array_equal(first.positions_m, on_two.positions_m)
    assert on_two.workers == 2 and first.history == on_two.history


def test_every_search_of_a_count_ends_before_the_count_is_rejected(cafeteria):
    settings = OptimizerSettings(target_rmse_m=0.20, restarts=2, workers=1)
    result = optimize_placement(cafeteria, cafeteria.samples(), settings)
    rejected, accepted = result.history[0], result.history[-1]
    assert not rejected.target_met and rejected.spread.searches == 3  # corners and midpoints, two random
    assert accepted.target_met and accepted.spread.searches == 4  # and the grown layout
    assert rejected.spread.best_m == rejected.objective_m <= rejected.spread.median_m <= rejected.spread.worst_m
    assert 1 <= accepted.spread.near_best <= accepted.spread.searches and not result.budget_exhausted


def test_a_spent_budget_ends_the_search_with_a_layout_and_says_so(cafeteria):
    started_s = time.monotonic()
    result = optimize_placement(cafeteria, cafeteria.samples(), OptimizerSettings(budget_s=0.2, workers=1))
    assert result.budget_exhausted and len(result.positions_m) >= 8
    assert time.monotonic() - started_s < 10.0  # one search per later count


def test_a_design_for_several_routes_meets_the_target_only_on_every_route(cafeteria):
    selection = cafeteria.selection("trajectory,cafeteria_loop:3")
    result = optimize_placement(cafeteria, selection, OptimizerSettings(target_rmse_m=0.20, restarts=1, workers=1))
    trajectory_m, loop_m = result.set_means_m
    assert result.objective_m == pytest.approx(0.25 * trajectory_m + 0.75 * loop_m)
    assert result.target_met and max(result.set_means_m) <= 0.20
    assert all(max(step.set_means_m) > 0.20 for step in result.history[:-1])


def test_unreachable_target_is_reported_with_the_best_bound(util_arena):
    settings = OptimizerSettings(pair_kind="ring", target_rmse_m=0.001, max_anchors=5, restarts=0)
    result = optimize_placement(util_arena, util_arena.samples("flight_volume_corners"), settings)
    assert not result.target_met
    assert [step.anchors for step in result.history] == [4, 5]
    assert result.objective_m == pytest.approx(result.history[-1].objective_m)


@pytest.mark.parametrize("workers", [1, 2])
def test_progress_is_reported_as_each_search_ends_with_the_work_done(util_arena, workers):
    reports = []
    settings = OptimizerSettings(pair_kind="ring", target_rmse_m=1.0, restarts=2, workers=workers)
    optimize_placement(util_arena, util_arena.samples("flight_volume_corners"), settings, progress=reports.append)
    assert [report.event for report in reports] == ["count_start", "search", "search", "search", "count"]
    assert [report.searches_done for report in reports[1:4]] == [1, 2, 3] and reports[-1].workers == workers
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
        optimize_placement(util_arena, util_arena.samples(), OptimizerSettings(workers=1), checkpoint=checkpoint)
    assert len(calls) == 5


def test_a_checkpoint_that_raises_stops_the_worker_processes_within_a_second(cafeteria):
    class RunStoppedError(Exception):
        pass

    started_s = time.monotonic()

    def checkpoint():
        if time.monotonic() - started_s > 2.0:
            raise RunStoppedError

    with pytest.raises(RunStoppedError):
        optimize_placement(cafeteria, cafeteria.samples(), OptimizerSettings(workers=2), checkpoint=checkpoint)
    assert time.monotonic() - started_s < 3.0


def test_blocked_link_tables_equal_the_tables_built_at_once(cafeteria, cafeteria_model, monkeypatch):
    monkeypatch.setattr("uwb_placement.core.placement_model._BUILD_BLOCK_LINKS", 1000)
    blocked = PlacementModel(cafeteria, cafeteria.samples(), mounting_candidates(cafeteria), 0.1, 5.0)
    np.testing.assert_array_equal(blocked.units, cafeteria_model.units)
    np.testing.assert_array_equal(blocked.tag_links.blocked, cafeteria_model.tag_links.blocked)
    # The obstruction sums are float32 products, rounded as BLAS blocks them.
    np.testing.assert_allclose(blocked.tag_links.excess_delay_m, cafeteria_model.tag_links.excess_delay_m, rtol=1e-6)
    np.testing.assert_allclose(blocked.tag_links.variance_m2, cafeteria_model.tag_links.variance_m2, rtol=1e-6)


# What a pipe takes without waiting for its reader (Linux): a worker being spawned reads its
# start-up data only once its interpreter runs.
PIPE_CAPACITY_BYTES = 65_536


def test_a_model_with_shared_tables_pickles_small_whatever_its_points_and_scores_the_same(util_arena, tmp_path):
    points = np.random.default_rng(0).uniform([-3.0, -4.0, 0.5], [4.0, 3.5, 2.5], (20_000, 3))
    model = PlacementModel(util_arena, points, mounting_candidates(util_arena), 0.1, 5.0)
    layout, pairs = np.arange(8), pair_indices(pairs_for("ring", range(8)), range(8))
    model.share_tables(tmp_path)
    sent = pickle.dumps(model)
    assert len(sent) < PIPE_CAPACITY_BYTES
    assert pickle.loads(sent).objective(layout, pairs) == model.objective(layout, pairs)


def test_max_anchors_below_four_pairs_is_refused():
    with pytest.raises(ValueError, match="below the minimum of 8 anchors"):
        OptimizerSettings(pair_kind="disjoint", max_anchors=6)


@pytest.mark.parametrize(
    ("settings", "message"),
    [({"target_rmse_m": 0.0}, "target_rmse_m must be a finite number > 0"),
     ({"sigma_m": 1e300}, r"sigma \(the LOS TDOA noise std\) must be within"),
     ({"max_anchors": 300}, "exceeds the 256 anchor ids"),
     ({"restarts": -1}, "restarts, patience and workers must be ≥ 0"), ({"workers": -2}, "workers must be ≥ 0"),
     ({"budget_s": 0.0}, "budget_s must be a finite number > 0"), ({"pair_kind": "0-1"}, "pair kind must be one of"),
     ({"min_anchors": 9}, "min_anchors 9 is odd"), ({"seed": -1}, "seed must be ≥ 0, got -1"),
     ({"min_anchors": 20, "max_anchors": 16}, r"below the minimum of 20 anchors \(min_anchors 20\)")],
)
def test_unusable_settings_are_refused_with_a_reason(settings, message):
    with pytest.raises(ValueError, match=message):
        OptimizerSettings(**settings)
