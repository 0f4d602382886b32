"""What an optimization will cost, known before it starts: its memory and its least work.

Memory: the link tables keep 41 bytes per (sample point, mounting candidate) link (a unit
vector 24, NLOS delay and variance 16, the blocked flag 1); the bound of a whole layout
needs ≈ 120 bytes per (point, pair) while it is computed; building and scoring add bounded
work arrays (`_WORK_ARRAYS_BYTES`) in every process. Worker processes share one more copy
of the tables (search_pool.py maps a file of them); when the work arrays do not fit, fewer
workers are used.

Work is counted in terms, one (point, candidate, moving pair) of a scoring call, the unit of
`PlacementModel.evaluations`. The least a run does is one sweep of every search at the first
anchor count, shared by the workers; the most is its budget (`budget_s`). Seconds per term
are measured on this machine (a Pi 4 is ≈ 3× slower than a desktop core), on the request's
own environment and points.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np

from uwb_placement.core.environment import Environment
from uwb_placement.core.mounting import mounting_candidates
from uwb_placement.core.optimizer import OptimizerSettings
from uwb_placement.core.pairs import pair_indices, pairs_for
from uwb_placement.core.placement_model import PlacementModel

_BYTES_PER_LINK = 41
_BYTES_PER_POINT_PAIR = 120
_WORK_ARRAYS_BYTES = 150e6  # scoring chunks and table blocks (placement_model._CHUNK_VALUES, _BUILD_BLOCK_LINKS)
_CALIBRATION_POINTS = 256


@dataclass(frozen=True)
class Workload:
    points: int
    candidates: int
    workers: int
    memory_bytes: float  # the caller's copy and every worker's
    least_terms: float

    def least_s(self, seconds_per_term: float) -> float:
        return self.least_terms * seconds_per_term / self.workers


def _pair_count(kind: str, anchors: int) -> int:
    return len(pairs_for(kind, range(anchors)))


def estimate_workload(points: int, candidates: int, settings: OptimizerSettings,
                      workers: int | None = None) -> Workload:
    """The memory (bytes) and the least work (terms) of `optimize_placement` on `workers`
    processes (default: the settings')."""
    workers = settings.worker_count() if workers is None else workers
    first = settings.first_count()
    largest = first + (settings.max_anchors - first) // settings.growth * settings.growth
    tables = _BYTES_PER_LINK * float(points) * candidates
    work = _BYTES_PER_POINT_PAIR * float(points) * _pair_count(settings.pair_kind, largest) + _WORK_ARRAYS_BYTES
    memory = tables + work if workers == 1 else 2 * tables + (workers + 1) * work
    # K steps, each scoring every candidate over the pairs of its anchor (2P/K on average): 2P.
    sweep_terms = 2.0 * float(points) * candidates * _pair_count(settings.pair_kind, first)
    return Workload(points, candidates, workers, memory, settings.searches_per_count(first=True) * sweep_terms)


def measure_seconds_per_term(environment: Environment, samples_m: np.ndarray, candidates_m: np.ndarray,
                             settings: OptimizerSettings) -> float:
    """Seconds one term takes here: one anchor's step over every candidate, on up to 256 of the
    points (the faster of two tries, the first warms the caches)."""
    points = np.asarray(samples_m, float).reshape(-1, 3)[:_CALIBRATION_POINTS]
    model = PlacementModel(environment, points, candidates_m, settings.sigma_m, settings.cap_m)
    count = min(settings.first_count(), len(candidates_m))
    layout = np.random.default_rng(0).choice(len(candidates_m), count, replace=False)
    pairs = pair_indices(pairs_for(settings.pair_kind, range(count)), range(count))
    options = np.arange(len(candidates_m))[:, None]
    fastest_s = np.inf
    for _ in range(2):
        before, started_s = model.evaluations, time.perf_counter()
        model.score_variants(layout, pairs, [0], options)
        fastest_s = min(fastest_s, (time.perf_counter() - started_s) / max(model.evaluations - before, 1))
    return fastest_s


def workload_problem(workload: Workload, seconds_per_term: float, max_memory_bytes: float, max_duration_s: float,
                     budget_s: float) -> str | None:
    """Why a run of `workload` must not start (memory or time over the limits), or None."""
    size = f"{workload.points:,} sample points × {workload.candidates:,} mounting candidates"
    if workload.memory_bytes > max_memory_bytes:
        return (f"the optimization needs ≈ {workload.memory_bytes / 1e9:.1f} GB for {size}, more than the "
                f"{max_memory_bytes / 1e6:,.0f} MB allowed: use fewer sample points (a coarser grid)")
    if budget_s > max_duration_s:
        return (f"a budget of {describe_duration(budget_s)} is more than the {describe_duration(max_duration_s)} "
                "allowed: ask for a smaller budget")
    least_s = workload.least_s(seconds_per_term)
    if least_s > max_duration_s:
        return (f"the optimization would take at least {describe_duration(least_s)} here on {workload.workers} "
                f"worker(s) for {size}, more than the {describe_duration(max_duration_s)} allowed: use fewer sample "
                "points, fewer restarts or a smaller max_anchors")
    return None


class WorkloadError(ValueError):
    """An optimization too large for the limits; the message gives the estimate and what to change."""


# Memory a run may take when no limit is set: what can be allocated now, less a margin for the rest.
_AVAILABLE_FRACTION = 0.8


def admit(environment: Environment, samples_m: np.ndarray, settings: OptimizerSettings,
          max_memory_bytes: float | None, max_duration_s: float) -> tuple[Workload, float]:
    """The run's workload and the seconds a term takes here, once both limits hold (memory
    None: 80% of the memory available now), on as many of the settings' workers as the memory
    holds; WorkloadError with the estimate otherwise."""
    candidates = len(mounting_candidates(environment))
    if max_memory_bytes is None:
        max_memory_bytes = _AVAILABLE_FRACTION * available_memory_bytes()
    workers = settings.worker_count()
    while workers > 1 and estimate_workload(len(samples_m), candidates, settings, workers).memory_bytes \
            > max_memory_bytes:
        workers -= 1
    workload = estimate_workload(len(samples_m), candidates, settings, workers)
    # Memory first: the speed measurement itself is cheap, but pointless for a refused run.
    problem = workload_problem(workload, 0.0, max_memory_bytes, max_duration_s, settings.budget_s)
    seconds_per_term = 0.0
    if problem is None:
        seconds_per_term = measure_seconds_per_term(environment, samples_m, mounting_candidates(environment),
                                                    settings)
        problem = workload_problem(workload, seconds_per_term, max_memory_bytes, max_duration_s, settings.budget_s)
    if problem is not None:
        raise WorkloadError(problem)
    return workload, seconds_per_term


def available_memory_bytes() -> float:
    """What the kernel says can be allocated without swapping (MemAvailable), else the free pages."""
    try:
        with open("/proc/meminfo") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))


def describe_duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    return f"{seconds / 60:.0f} min" if seconds < 7200 else f"{seconds / 3600:.1f} h"
