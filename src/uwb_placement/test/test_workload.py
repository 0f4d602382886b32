"""What an optimization will cost, estimated before it starts, against what runs measure."""

import tracemalloc

import numpy as np
import pytest

from uwb_placement.core.mounting import mounting_candidates
from uwb_placement.core.optimizer import OptimizerSettings, optimize_placement
from uwb_placement.core.workload import admit, estimate_workload, measure_seconds_per_term, workload_problem

GB = 1e9


@pytest.mark.parametrize("pair_kind", ["disjoint", "ring", "all"])
def test_the_work_of_a_run_is_at_least_the_least_estimated(util_arena, pair_kind):
    settings = OptimizerSettings(pair_kind=pair_kind, target_rmse_m=0.05, max_anchors=10, restarts=1, workers=1)
    samples = util_arena.samples("flight_volume_corners")
    reports = []
    optimize_placement(util_arena, samples, settings, progress=reports.append)
    workload = estimate_workload(len(samples), len(mounting_candidates(util_arena)), settings)
    assert workload.least_terms <= reports[-1].terms_done


def test_the_memory_estimate_covers_what_building_and_running_take(cafeteria):
    settings = OptimizerSettings(target_rmse_m=1.0, max_anchors=8, restarts=0, max_sweeps=1, workers=1)
    samples = np.random.default_rng(0).uniform([0, 0, 1], [8, 4, 2], (800, 3))
    tracemalloc.start()
    try:
        optimize_placement(cafeteria, samples, settings)
        _, peak_bytes = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    estimate = estimate_workload(len(samples), len(mounting_candidates(cafeteria)), settings).memory_bytes
    assert peak_bytes <= estimate <= 3 * peak_bytes


def test_a_run_too_large_for_the_memory_is_refused_naming_its_size():
    workload = estimate_workload(990_000, 888, OptimizerSettings(), workers=1)
    problem = workload_problem(workload, 2.5e-7, max_memory_bytes=2 * GB, max_duration_s=600, budget_s=120)
    assert problem.startswith("the optimization needs ≈ 37.") and "990,000 sample points × 888" in problem


def test_the_workers_share_one_copy_of_the_tables_and_each_has_its_work_arrays():
    one, two, four = (estimate_workload(100_000, 888, OptimizerSettings(), workers) for workers in (1, 2, 4))
    tables = 41 * 100_000 * 888
    work = one.memory_bytes - tables
    assert two.memory_bytes == pytest.approx(2 * tables + 3 * work)
    assert four.memory_bytes == pytest.approx(2 * tables + 5 * work)


def test_fewer_workers_are_used_when_their_copies_do_not_fit(cafeteria):
    samples = cafeteria.samples("floor")
    one = estimate_workload(len(samples), len(mounting_candidates(cafeteria)), OptimizerSettings(), workers=1)
    workload, _ = admit(cafeteria, samples, OptimizerSettings(workers=2), 1.5 * one.memory_bytes, 600)
    assert workload.workers == 1


def test_a_run_too_long_for_the_time_allowed_is_refused_with_the_estimate():
    workload = estimate_workload(100_000, 888, OptimizerSettings(restarts=8), workers=2)
    problem = workload_problem(workload, 2.5e-7, max_memory_bytes=64 * GB, max_duration_s=600, budget_s=120)
    # 9 searches × one sweep (2 × 100,000 × 888 × 4 pairs) × 2.5e-7 s / 2 workers = 13 min
    assert "would take at least 13 min here on 2 worker(s)" in problem and "more than the 10 min allowed" in problem


def test_a_budget_beyond_the_time_allowed_is_refused():
    workload = estimate_workload(22, 888, OptimizerSettings())
    problem = workload_problem(workload, 2.5e-7, max_memory_bytes=8 * GB, max_duration_s=60, budget_s=120)
    assert problem == "a budget of 2 min is more than the 60 s allowed: ask for a smaller budget"


def test_a_small_run_is_accepted(cafeteria):
    workload = estimate_workload(len(cafeteria.samples()), len(mounting_candidates(cafeteria)), OptimizerSettings())
    assert workload_problem(workload, 2.5e-7, max_memory_bytes=2 * GB, max_duration_s=600, budget_s=120) is None


def test_the_speed_here_is_measured_on_the_request_itself(cafeteria):
    seconds = measure_seconds_per_term(cafeteria, cafeteria.samples(), mounting_candidates(cafeteria),
                                       OptimizerSettings())
    assert 1e-10 < seconds < 1e-5
