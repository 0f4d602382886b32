"""Anchor placement: the fewest anchors whose best layout meets the target, and that layout.

The objective 𝓜 (placement_model.py) is the weighted mean bound over the sample points of
one or several sample sets (routes, regions). At each anchor count several independent
searches (search.py: BCM, then perturbation moves) start from different layouts: the
corners-and-midpoints layout, the previous count's best grown by the greedy best new
anchors, and `restarts` random layouts. They run side by side on the cores (search_pool.py);
the count's best layout is the best of them, and their spread (how many ended within 0.5%
of it) says how sure that answer is.

Anchor count: start at 4 pairs (8 anchors for disjoint pairs, 4 for ring or all pairs);
a count is accepted when its best layout brings every sample set's mean bound to the target,
and rejected only after all its searches failed; then one more pair (two anchors for
disjoint pairs, one otherwise), up to `max_anchors` (then the target is reported infeasible
with the best 𝓜 reached). The result carries a floor no layout of that count can beat
(lower_bound.py).

Deterministic for a given seed: every search has its own start and generator, whatever
the number of workers and whichever ends first. `budget_s` bounds the whole run: searches
still running then end with their best so far, a count begun after it gets one search, and
the result says the budget ended the search (a larger budget may then find a better layout).

Long runs report `OptimizerProgress` as each search ends and call `checkpoint()` between
pieces of work of well under a second, so a caller can stop one (the checkpoint raises);
`workload.py` says what a run will cost before it starts.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from uwb_placement.core.bound import BoundResult, check_sigma
from uwb_placement.core.environment import Environment
from uwb_placement.core.lower_bound import layout_floor
from uwb_placement.core.mounting import corner_midpoint_capacity, corner_midpoint_layout, mounting_candidates
from uwb_placement.core.pairs import PAIR_SET_KINDS, pair_indices, pairs_for
from uwb_placement.core.placement_model import Checkpoint, PlacementModel
from uwb_placement.core.samples import SampleSelection
from uwb_placement.core.search import SearchOutcome, SearchSettings, reposition
from uwb_placement.core.search_pool import SearchJob, SearchPool, available_cores

MINIMUM_PAIRS = 4
MAX_ANCHORS = 256  # anchor ids are uint8
# A search that ends within this fraction of the count's best found the best layout too.
NEAR_BEST_FRACTION = 0.005


@dataclass(frozen=True)
class OptimizerSettings:
    sigma_m: float = 0.1
    pair_kind: str = "disjoint"
    target_rmse_m: float = 0.20
    max_anchors: int = 16
    min_anchors: int | None = None  # default: 4 pairs' worth
    restarts: int = 8  # random starts per count, besides corners-and-midpoints and the grown layout
    patience: int = 6  # perturbation moves in a row without gain before a search ends
    max_sweeps: int = 8
    tolerance_m: float = 1e-4
    cap_m: float = 5.0
    new_anchor_samples: int = 2000
    seed: int = 0
    budget_s: float = 120.0  # the whole run's wall-clock time
    workers: int = 0  # processes for the searches; 0: one per core

    def __post_init__(self) -> None:
        if self.pair_kind not in PAIR_SET_KINDS:
            raise ValueError(
                f"pair kind must be one of {', '.join(PAIR_SET_KINDS)} to optimize, got {self.pair_kind!r}"
            )
        check_sigma(self.sigma_m)
        for name in ("target_rmse_m", "cap_m", "budget_s"):
            if not (getattr(self, name) > 0 and math.isfinite(getattr(self, name))):
                raise ValueError(f"{name} must be a finite number > 0, got {getattr(self, name)}")
        if self.seed < 0:  # numpy's generators take none, and would say so without naming it
            raise ValueError(f"seed must be ≥ 0, got {self.seed}")
        if self.restarts < 0 or self.patience < 0 or self.workers < 0:
            raise ValueError("restarts, patience and workers must be ≥ 0")
        if self.max_sweeps < 1 or self.new_anchor_samples < 1:
            raise ValueError("max_sweeps and new_anchor_samples must be ≥ 1")
        if self.max_anchors > MAX_ANCHORS:
            raise ValueError(f"max_anchors {self.max_anchors} exceeds the {MAX_ANCHORS} anchor ids (uint8)")
        if self.min_anchors is not None and self.pair_kind == "disjoint" and self.min_anchors % 2:
            raise ValueError(f"min_anchors {self.min_anchors} is odd; disjoint pairs need an even number of anchors")
        if self.first_count() > self.max_anchors:
            reason = (f"min_anchors {self.min_anchors}" if self.first_count() == self.min_anchors
                      else f"{MINIMUM_PAIRS} {self.pair_kind} pairs")
            raise ValueError(f"max_anchors {self.max_anchors} is below the minimum of {self.first_count()} anchors "
                             f"({reason})")

    @property
    def growth(self) -> int:
        """Anchors added per extra pair."""
        return 2 if self.pair_kind == "disjoint" else 1

    def first_count(self) -> int:
        minimum = 2 * MINIMUM_PAIRS if self.pair_kind == "disjoint" else MINIMUM_PAIRS
        return max(minimum, self.min_anchors or 0)

    def searches_per_count(self, first: bool) -> int:
        """Corners and midpoints, the grown layout (after the first count), the random starts."""
        return 1 + (not first) + self.restarts

    def worker_count(self) -> int:
        """Processes a run uses: `workers` (0: the cores), never more than a count's searches."""
        return max(1, min(self.workers or available_cores(), self.searches_per_count(first=False)))

    def search_settings(self) -> SearchSettings:
        return SearchSettings(self.max_sweeps, self.tolerance_m, self.patience, self.new_anchor_samples,
                              disjoint_pairs=self.pair_kind == "disjoint")


@dataclass(frozen=True)
class SearchSpread:
    """What a count's searches found: how sure its best layout is."""

    searches: int
    best_m: float
    median_m: float
    worst_m: float
    near_best: int  # searches that ended within NEAR_BEST_FRACTION of the best
    cut_short: int  # searches the budget ended early

    @classmethod
    def of(cls, outcomes: list[SearchOutcome]) -> SearchSpread:
        found = np.array([outcome.objective_m for outcome in outcomes])
        best = float(found.min())
        return cls(len(found), best, float(np.median(found)), float(found.max()),
                   int((found <= best * (1 + NEAR_BEST_FRACTION)).sum()),
                   sum(outcome.cut_short for outcome in outcomes))

    def describe(self) -> str:
        cut = f", {self.cut_short} cut short by the budget" if self.cut_short else ""
        return (f"{self.near_best} of {self.searches} searches within {100 * NEAR_BEST_FRACTION:g}% of the best "
                f"(median {self.median_m:.4f} m, worst {self.worst_m:.4f} m{cut})")


@dataclass(frozen=True)
class CountStep:
    anchors: int
    pairs: int
    objective_m: float
    baseline_objective_m: float
    set_means_m: tuple[float, ...]  # each sample set's mean bound (capped), in the selection's order
    target_met: bool
    spread: SearchSpread


@dataclass(frozen=True)
class PlacementResult:
    positions_m: np.ndarray  # (K, 3), anchor ids 0..K-1
    pairs: list[tuple[int, int]]
    objective_m: float
    baseline_objective_m: float  # corners-and-midpoints layout, same count and pairs
    target_rmse_m: float
    target_met: bool
    bound: BoundResult  # at the sample points
    selection: SampleSelection
    set_means_m: tuple[float, ...]
    floor_m: float  # no layout of this count does better (lower_bound.py)
    budget_exhausted: bool
    workers: int
    history: list[CountStep] = field(default_factory=list)
    candidates: int = 0


@dataclass(frozen=True)
class OptimizerProgress:
    """Where a run stands: a count begins ("count_start"), one of its searches ends ("search"),
    the count is done ("count")."""

    event: str
    anchors: int
    pairs: int
    searches_done: int
    searches: int
    best_objective_m: float  # best 𝓜 at this count so far (inf before the first search ends)
    terms_done: int  # scoring terms so far, every worker's
    workers: int
    elapsed_s: float

    def describe(self) -> str:
        where = f"{self.anchors} anchors / {self.pairs} pairs"
        if self.event == "count":
            return f"{where}: mean bound {self.best_objective_m:.4f} m"
        best = "" if math.isinf(self.best_objective_m) else f", best {self.best_objective_m:.4f} m"
        return f"{where}: {self.searches_done} of {self.searches} searches done on {self.workers} worker(s){best}"


def as_selection(samples: SampleSelection | np.ndarray) -> SampleSelection:
    """A bare (N, 3) point array is one unnamed sample set."""
    if isinstance(samples, SampleSelection):
        return samples
    return SampleSelection(("points",), (1.0,), (np.asarray(samples, float).reshape(-1, 3),))


class _Run:
    """One optimization: the model, the pool, the clock and the progress reports."""

    def __init__(self, environment: Environment, selection: SampleSelection, settings: OptimizerSettings,
                 progress: Callable[[OptimizerProgress], None] | None, checkpoint: Checkpoint | None) -> None:
        self.started_s = time.monotonic()
        self.deadline_s = self.started_s + settings.budget_s
        self.environment, self.selection, self.settings = environment, selection, settings
        self.candidates_m = mounting_candidates(environment)
        self.model = PlacementModel(environment, selection.points_m, self.candidates_m, settings.sigma_m,
                                    settings.cap_m, checkpoint, selection.point_weights())
        self.checkpoint = checkpoint
        self._progress = progress
        self.terms_done = 0
        self.workers = settings.worker_count()

    def report(self, event: str, anchors: int, pairs: int, done: int, searches: int, best_m: float) -> None:
        if self._progress is not None:
            self._progress(OptimizerProgress(event, anchors, pairs, done, searches, best_m,
                                             self.terms_done + self.model.evaluations, self.workers,
                                             time.monotonic() - self.started_s))

    def set_means(self, layout: np.ndarray, pairs: np.ndarray) -> tuple[float, ...]:
        capped = self.model.capped_rmse(layout, pairs)
        return tuple(float(part.mean()) for part in self.selection.per_set(capped))

    def jobs(self, count: int, pairs: np.ndarray, previous_best: np.ndarray | None) -> list[SearchJob]:
        """The count's searches: corners and midpoints, the grown previous best, random starts;
        one search only once the budget is spent."""
        settings, seed = self.settings, self.settings.seed
        starts = [corner_midpoint_layout(self.environment, self.candidates_m, count)]
        if previous_best is not None:
            starts.insert(0, _grow(self.model, previous_best, count, settings, np.random.default_rng([seed, count])))
        starts += [np.random.default_rng([seed, count, k]).choice(len(self.candidates_m), count, replace=False)
                   for k in range(settings.restarts)]
        spent = time.monotonic() > self.deadline_s
        return [SearchJob(start, pairs, (seed, count, k, 1), math.inf if spent else self.deadline_s)
                for k, start in enumerate(starts[:1] if spent else starts)]


def optimize_placement(environment: Environment, samples: SampleSelection | np.ndarray, settings: OptimizerSettings,
                       progress: Callable[[OptimizerProgress], None] | None = None,
                       checkpoint: Checkpoint | None = None) -> PlacementResult:
    """The fewest anchors meeting `settings.target_rmse_m` over `samples`, and their best layout
    (or the best reachable within max_anchors).

    `progress` hears of every search; `checkpoint()` is called between pieces of work and may
    raise to stop the run (the exception propagates)."""
    selection = as_selection(samples)
    run = _Run(environment, selection, settings, progress, checkpoint)
    # No more anchors fit than there are candidates (or corners and midpoints for the baseline):
    # there the target is reported infeasible, as at max_anchors.
    most_anchors = min(settings.max_anchors, len(run.candidates_m), corner_midpoint_capacity(environment))
    history: list[CountStep] = []
    best_layout: np.ndarray | None = None
    count, budget_exhausted = settings.first_count(), False
    with SearchPool(run.model, settings.search_settings(), run.workers, checkpoint) as pool:
        while True:
            pairs = pair_indices(pairs_for(settings.pair_kind, range(count)), range(count))
            jobs = run.jobs(count, pairs, best_layout)
            budget_exhausted |= len(jobs) < settings.searches_per_count(first=best_layout is None)
            best_layout, step = _search_count(run, pool, count, pairs, jobs)
            budget_exhausted |= step.spread.cut_short > 0
            history.append(step)
            if step.target_met or count + settings.growth > most_anchors:
                break
            count += settings.growth
    floor_m = layout_floor(run.model, len(pairs))
    return PlacementResult(
        positions_m=run.candidates_m[best_layout], pairs=[tuple(map(int, pair)) for pair in pairs],
        objective_m=step.objective_m, baseline_objective_m=step.baseline_objective_m,
        target_rmse_m=settings.target_rmse_m, target_met=step.target_met, bound=run.model.bound(best_layout, pairs),
        selection=selection, set_means_m=step.set_means_m, floor_m=floor_m, budget_exhausted=budget_exhausted,
        workers=run.workers, history=history, candidates=len(run.candidates_m),
    )


def _search_count(run: _Run, pool: SearchPool, count: int, pairs: np.ndarray,
                  jobs: list[SearchJob]) -> tuple[np.ndarray, CountStep]:
    """The best layout of `count` anchors over the jobs' searches, and the count's record."""
    found: dict[int, SearchOutcome] = {}

    def on_done(index: int, outcome: SearchOutcome) -> None:
        found[index] = outcome
        run.terms_done += outcome.terms if pool.workers > 1 else 0
        best_m = min(done.objective_m for done in found.values())
        run.report("search", count, len(pairs), len(found), len(jobs), best_m)

    run.report("count_start", count, len(pairs), 0, len(jobs), math.inf)
    outcomes = pool.run(jobs, on_done)
    best = min(range(len(outcomes)), key=lambda k: (outcomes[k].objective_m, k))
    layout = outcomes[best].layout
    baseline = corner_midpoint_layout(run.environment, run.candidates_m, count)
    set_means = run.set_means(layout, pairs)
    step = CountStep(count, len(pairs), outcomes[best].objective_m, run.model.objective(baseline, pairs), set_means,
                     target_met=max(set_means) <= run.settings.target_rmse_m, spread=SearchSpread.of(outcomes))
    run.report("count", count, len(pairs), len(jobs), len(jobs), step.objective_m)
    return layout, step


def _grow(model: PlacementModel, layout: np.ndarray, count: int, settings: OptimizerSettings,
          rng: np.random.Generator) -> np.ndarray:
    """`layout` plus the greedy best new anchors for `count` anchors in total."""
    moving = list(range(len(layout), count))
    grown = np.concatenate((layout, np.full(len(moving), -1)))
    pairs = pair_indices(pairs_for(settings.pair_kind, range(count)), range(count))
    return reposition(model, grown, pairs, moving, settings.new_anchor_samples, rng)
