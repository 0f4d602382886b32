"""Anchor placement by block coordinate-wise minimisation (BCM) and the anchor-count search.

Objective over the sample points Φ: 𝓜 = (1/N) Σ min(√M(p), cap); an unobservable point
counts as `cap_m` (default 5 m) so one bad point cannot dominate the mean.

*(choice)* BCM, consistent with the paper's abstract:
- a block is one anchor's position, chosen among the mounting candidates (mounting.py);
  one step scores every free candidate for that anchor in one vectorised call, with the
  rows of the pairs that do not contain it summed once, and keeps the best (the current
  position is a candidate, so 𝓜 never increases);
- sweeps over all anchors until a sweep gains less than `tolerance_m` or `max_sweeps`;
- starts: the corners-and-midpoints layout, the previous count's best layout grown by the
  greedy best new anchors, and `restarts` random layouts; the best result is kept.
- LOS/NLOS of every (candidate, sample point) and (candidate, candidate) link is computed
  once when the model is built.

Anchor count: start at 4 pairs (8 anchors for disjoint pairs, 4 for ring or all pairs);
while 𝓜 > target add one pair (two anchors for disjoint pairs, one otherwise, placed at the
best of up to `new_anchor_samples` candidate choices), re-run BCM; stop at the target or at
`max_anchors` (then the target is reported infeasible with the best 𝓜 reached).
Deterministic for a given seed.

Long runs report `OptimizerProgress` after every block step and call `checkpoint()` between
pieces of work of well under a second, so a caller can stop one (the checkpoint raises);
`workload.py` says what a run will cost before it starts.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from uwb_placement.core.bound import (
    BoundResult,
    PairRows,
    bound_from_information,
    check_sigma,
    information,
    pair_rows,
    unit_vectors,
)
from uwb_placement.core.environment import Environment
from uwb_placement.core.links import LinkStats, anchor_link_stats, tag_link_stats
from uwb_placement.core.mounting import corner_midpoint_capacity, corner_midpoint_layout, mounting_candidates
from uwb_placement.core.pairs import PAIR_SET_KINDS, pair_indices, pairs_for

MINIMUM_PAIRS = 4
MAX_ANCHORS = 256  # anchor ids are uint8
# Work arrays of one vectorised scoring call stay below this many float64 values.
_CHUNK_VALUES = 3_000_000
# The link tables are built this many (point, candidate) links at a time: the obstruction
# tests' temporaries (≈ 90 + 14 per obstruction bytes a link) stay near 50 MB.
_BUILD_BLOCK_LINKS = 400_000

Checkpoint = Callable[[], None]


@dataclass(frozen=True)
class OptimizerSettings:
    sigma_m: float = 0.1
    pair_kind: str = "disjoint"
    target_rmse_m: float = 0.20
    max_anchors: int = 16
    min_anchors: int | None = None  # default: 4 pairs' worth
    restarts: int = 3
    max_sweeps: int = 8
    tolerance_m: float = 1e-4
    cap_m: float = 5.0
    new_anchor_samples: int = 2000
    seed: int = 0

    def __post_init__(self) -> None:
        if self.pair_kind not in PAIR_SET_KINDS:
            raise ValueError(
                f"pair kind must be one of {', '.join(PAIR_SET_KINDS)} to optimize, got {self.pair_kind!r}"
            )
        check_sigma(self.sigma_m)
        for name in ("target_rmse_m", "cap_m"):
            if not (getattr(self, name) > 0 and math.isfinite(getattr(self, name))):
                raise ValueError(f"{name} must be a finite number > 0, got {getattr(self, name)}")
        if self.seed < 0:  # numpy's generators take none, and would say so without naming it
            raise ValueError(f"seed must be ≥ 0, got {self.seed}")
        if self.restarts < 0 or self.max_sweeps < 1 or self.new_anchor_samples < 1:
            raise ValueError("restarts must be ≥ 0, max_sweeps and new_anchor_samples ≥ 1")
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


class PlacementModel:
    """Link tables between mounting candidates and sample points, and the objective on them.

    `checkpoint()` is called between pieces of work (table blocks, scoring chunks); it may
    raise to stop. `evaluations` counts the (point, candidate, moving pair) terms scored.
    """

    def __init__(self, environment: Environment, samples_m: np.ndarray, candidates_m: np.ndarray,
                 sigma_m: float, cap_m: float, checkpoint: Checkpoint | None = None) -> None:
        self.environment = environment
        self.samples_m = np.asarray(samples_m, float).reshape(-1, 3)
        self.candidates_m = np.asarray(candidates_m, float).reshape(-1, 3)
        if not len(self.samples_m):
            raise ValueError("the sample set is empty")
        self.sigma_m, self.cap_m = sigma_m, cap_m
        self.checkpoint = checkpoint or (lambda: None)
        self.evaluations = 0
        self.units, self.tag_links = self._tag_tables()
        self.anchor_links = anchor_link_stats(environment, self.candidates_m)

    def _tag_tables(self) -> tuple[np.ndarray, LinkStats]:
        """Unit vectors (N, K, 3) and anchor–tag link statistics (N, K), built a block of points
        at a time into their final arrays (no second copy, bounded temporaries)."""
        shape = (len(self.samples_m), len(self.candidates_m))
        units = np.empty((*shape, 3))
        tag = LinkStats(np.empty(shape), np.empty(shape), np.empty(shape, bool))
        block = max(1, _BUILD_BLOCK_LINKS // max(shape[1], 1))
        for start in range(0, shape[0], block):
            self.checkpoint()
            points = self.samples_m[start:start + block]
            units[start:start + block] = unit_vectors(points, self.candidates_m)
            stats = tag_link_stats(self.environment, points, self.candidates_m)
            for table, values in zip(tag.arrays(), stats.arrays(), strict=True):
                table[start:start + block] = values
        return units, tag

    def rows(self, candidate_pairs: np.ndarray) -> PairRows:
        """Rows for pairs of candidate rows, any leading shape (..., 2) → (N, ..., )."""
        shape = (len(self.samples_m), *candidate_pairs.shape[:-1])
        rows = pair_rows(self.units, self.tag_links, self.anchor_links, candidate_pairs.reshape(-1, 2), self.sigma_m)
        return PairRows(rows.gradients.reshape(*shape, 3), rows.weights_per_m2.reshape(shape),
                        rows.bias_m.reshape(shape))

    def bound(self, layout: np.ndarray, pairs: np.ndarray) -> BoundResult:
        return bound_from_information(*information(self.rows(layout[pairs])))

    def objective(self, layout: np.ndarray, pairs: np.ndarray) -> float:
        return float(np.minimum(self.bound(layout, pairs).rmse_m, self.cap_m).mean())

    def score_variants(self, layout: np.ndarray, pairs: np.ndarray, moving: list[int], options: np.ndarray):
        """𝓜 for each row of `options` (S, len(moving)) put in place of the `moving` anchors.

        Options that put two anchors on one candidate score inf.
        """
        involves = np.isin(pairs, moving).any(axis=1)
        fixed_pairs, moving_pairs = pairs[~involves], pairs[involves]
        fixed_fisher, fixed_projection = information(self.rows(layout[fixed_pairs]))
        variants = np.repeat(layout[None], len(options), axis=0)
        variants[:, moving] = options
        scores = np.empty(len(options))
        terms_per_option = len(self.samples_m) * max(len(moving_pairs), 1)
        chunk = max(1, _CHUNK_VALUES // (terms_per_option * 9))
        for start in range(0, len(options), chunk):
            self.checkpoint()
            block = variants[start:start + chunk]
            self.evaluations += len(block) * terms_per_option
            fisher, projection = information(self.rows(block[:, moving_pairs]))
            result = bound_from_information(fisher + fixed_fisher[:, :, None],
                                            projection + fixed_projection[:, :, None])
            scores[start:start + chunk] = np.minimum(result.rmse_m, self.cap_m).mean(axis=0)
        sorted_variants = np.sort(variants, axis=1)
        scores[(np.diff(sorted_variants, axis=1) == 0).any(axis=1)] = np.inf
        return scores


@dataclass(frozen=True)
class CountStep:
    anchors: int
    pairs: int
    objective_m: float
    baseline_objective_m: float


@dataclass(frozen=True)
class PlacementResult:
    positions_m: np.ndarray  # (K, 3), anchor ids 0..K-1
    pairs: list[tuple[int, int]]
    objective_m: float
    baseline_objective_m: float  # corners-and-midpoints layout, same count and pairs
    target_rmse_m: float
    target_met: bool
    bound: BoundResult  # at the sample points
    history: list[CountStep] = field(default_factory=list)
    candidates: int = 0


@dataclass(frozen=True)
class OptimizerProgress:
    """Where a run stands, after each block step (event "step") and at each start ("start")
    and anchor count ("count")."""

    event: str
    anchors: int
    pairs: int
    start: int  # 1-based, of `starts` at this count
    starts: int
    best_objective_m: float  # best 𝓜 at this count so far (inf before the first start ends)
    terms_done: int  # scoring terms so far (PlacementModel.evaluations)

    def describe(self) -> str:
        where = f"{self.anchors} anchors / {self.pairs} pairs"
        if self.event == "count":
            return f"{where}: mean bound {self.best_objective_m:.4f} m"
        return f"{where}, start {self.start} of {self.starts}"


StepReport = Callable[[float], None]


class _ProgressReporter:
    """Tells `progress` (when there is one) where the run stands."""

    def __init__(self, progress: Callable[[OptimizerProgress], None] | None, model: PlacementModel) -> None:
        self._progress, self._model = progress, model
        self._where = (0, 0, 0, 0, math.inf)

    def now_at(self, anchors: int, pairs: int, start: int, starts: int, best_objective_m: float) -> None:
        self._where = (anchors, pairs, start, starts, best_objective_m)

    def __call__(self, event: str, objective_m: float = math.inf) -> None:
        if self._progress is not None:
            anchors, pairs, start, starts, best_m = self._where
            self._progress(OptimizerProgress(event, anchors, pairs, start, starts, min(best_m, objective_m),
                                             self._model.evaluations))


def coordinate_descent(model: PlacementModel, layout: np.ndarray, pairs: np.ndarray,
                       settings: OptimizerSettings, after_step: StepReport | None = None) -> tuple[np.ndarray, float]:
    """BCM from `layout` (candidate rows); returns the improved layout and its 𝓜.
    `after_step(𝓜)` is called after each anchor's step."""
    layout = layout.copy()
    current = model.objective(layout, pairs)
    all_candidates = np.arange(len(model.candidates_m))[:, None]
    for _sweep in range(settings.max_sweeps):
        at_sweep_start = current
        for anchor in range(len(layout)):
            scores = model.score_variants(layout, pairs, [anchor], all_candidates)
            best = int(np.argmin(scores))
            if scores[best] < current:
                layout[anchor], current = best, float(scores[best])
            if after_step is not None:
                after_step(current)
        if at_sweep_start - current < settings.tolerance_m:
            break
    return layout, current


def _grow(model: PlacementModel, layout: np.ndarray, count: int, settings: OptimizerSettings,
          rng: np.random.Generator) -> np.ndarray:
    """`layout` plus the greedy best new anchors for `count` anchors in total."""
    moving = list(range(len(layout), count))
    grown = np.concatenate((layout, np.full(len(moving), -1)))
    pairs = pair_indices(pairs_for(settings.pair_kind, range(count)), range(count))
    candidates = len(model.candidates_m)
    if len(moving) == 1:
        options = np.arange(candidates)[:, None]
    else:
        options = np.stack([rng.choice(candidates, len(moving), replace=False)
                            for _ in range(settings.new_anchor_samples)])
    scores = model.score_variants(grown, pairs, moving, options)
    grown[moving] = options[int(np.argmin(scores))]
    return grown


def optimize_placement(environment: Environment, samples_m: np.ndarray, settings: OptimizerSettings,
                       progress: Callable[[OptimizerProgress], None] | None = None,
                       checkpoint: Checkpoint | None = None) -> PlacementResult:
    """Find the anchor count and positions meeting `settings.target_rmse_m` (or the best reachable).

    `progress` hears of every step; `checkpoint()` is called between pieces of work and may
    raise to stop the run (the exception propagates)."""
    rng = np.random.default_rng(settings.seed)
    candidates_m = mounting_candidates(environment)
    model = PlacementModel(environment, samples_m, candidates_m, settings.sigma_m, settings.cap_m, checkpoint)
    reporter = _ProgressReporter(progress, model)
    history: list[CountStep] = []
    best_layout: np.ndarray | None = None
    count = settings.first_count()
    # No more anchors fit than there are candidates (or corners and midpoints for the baseline):
    # there the target is reported infeasible, as at max_anchors.
    most_anchors = min(settings.max_anchors, len(candidates_m), corner_midpoint_capacity(environment))
    while True:
        pairs = pair_indices(pairs_for(settings.pair_kind, range(count)), range(count))
        baseline = corner_midpoint_layout(environment, candidates_m, count)
        starts = [baseline] + [rng.choice(len(candidates_m), count, replace=False) for _ in range(settings.restarts)]
        if best_layout is not None:
            starts.insert(1, _grow(model, best_layout, count, settings, rng))
        best_objective = np.inf
        for number, start in enumerate(starts):
            reporter.now_at(count, len(pairs), number + 1, len(starts), best_objective)
            reporter("start")
            layout, objective = coordinate_descent(model, start, pairs, settings,
                                                   lambda objective_m: reporter("step", objective_m))
            if objective < best_objective:
                best_layout, best_objective = layout, objective
        baseline_objective = model.objective(baseline, pairs)
        history.append(CountStep(count, len(pairs), best_objective, baseline_objective))
        reporter("count", best_objective)
        if best_objective <= settings.target_rmse_m or count + settings.growth > most_anchors:
            break
        count += settings.growth
    return PlacementResult(
        positions_m=candidates_m[best_layout], pairs=[tuple(map(int, pair)) for pair in pairs],
        objective_m=best_objective, baseline_objective_m=baseline_objective,
        target_rmse_m=settings.target_rmse_m, target_met=best_objective <= settings.target_rmse_m,
        bound=model.bound(best_layout, pairs), history=history, candidates=len(candidates_m),
    )
