"""One search for the best layout of a given anchor count: BCM from a start, then perturbation moves.

BCM, consistent with the paper's abstract: a block is one anchor's position, chosen among
the mounting candidates; one step scores every candidate for that anchor in one vectorised
call and keeps the best (the current position is a candidate, so 𝓜 never increases); sweeps
over all anchors until a sweep gains less than `tolerance_m` or `max_sweeps`.

BCM ends where no single anchor's move helps. On cafeteria/hallway such layouts lie up to
10% above the best one, several anchors away from it (e.g. a pair on the cafeteria's east
wall instead of one across the building). *(choice)* A search therefore goes on from there
by iterated local search: one block of anchors (a disjoint pair; two anchors of a ring or
all-pairs set) is taken out and put back at the best of `new_anchor_samples` sampled
positions, then BCM again, and the result is kept when it is better. The search ends after
`patience` such moves in a row without gain, or at its deadline with its best so far.

Everything random comes from the generator the caller gives, so a search is a function of
its start, its seed and its deadline.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from uwb_placement.core.placement_model import PlacementModel

StepReport = Callable[[float], None]
# A move must gain more than this (m) to be kept: equal layouts found again are no gain.
_GAIN_M = 1e-9


@dataclass(frozen=True)
class SearchSettings:
    max_sweeps: int = 8
    tolerance_m: float = 1e-4
    patience: int = 8
    new_anchor_samples: int = 2000
    disjoint_pairs: bool = True  # blocks of a move: the pairs (disjoint), else two anchors


@dataclass(frozen=True)
class SearchOutcome:
    layout: np.ndarray  # candidate rows
    objective_m: float
    descents: int
    cut_short: bool  # the deadline ended it
    terms: int  # scoring terms it took (PlacementModel.evaluations)


def coordinate_descent(model: PlacementModel, layout: np.ndarray, pairs: np.ndarray, settings: SearchSettings,
                       after_step: StepReport | None = None,
                       deadline_s: float = math.inf) -> tuple[np.ndarray, float]:
    """BCM from `layout` (candidate rows); returns the improved layout and its 𝓜. `after_step(𝓜)`
    is called after each anchor's step; past `deadline_s` (time.monotonic) no step starts."""
    layout = layout.copy()
    current = model.objective(layout, pairs)
    all_candidates = np.arange(len(model.candidates_m))[:, None]
    for _sweep in range(settings.max_sweeps):
        at_sweep_start = current
        for anchor in range(len(layout)):
            if time.monotonic() > deadline_s:
                return layout, current
            scores = model.score_variants(layout, pairs, [anchor], all_candidates)
            best = int(np.argmin(scores))
            if scores[best] < current:
                layout[anchor], current = best, float(scores[best])
            if after_step is not None:
                after_step(current)
        if at_sweep_start - current < settings.tolerance_m:
            break
    return layout, current


def reposition(model: PlacementModel, layout: np.ndarray, pairs: np.ndarray, moving: list[int], samples: int,
               rng: np.random.Generator) -> np.ndarray:
    """`layout` with the `moving` anchors at their best of every candidate (one anchor) or of
    `samples` random choices (several; a choice that reuses a candidate scores inf)."""
    candidates = len(model.candidates_m)
    if len(moving) == 1:
        options = np.arange(candidates)[:, None]
    else:
        options = rng.integers(0, candidates, (samples, len(moving)))
    moved = layout.copy()
    moved[moving] = options[int(np.argmin(model.score_variants(layout, pairs, moving, options)))]
    return moved


def search(model: PlacementModel, start: np.ndarray, pairs: np.ndarray, settings: SearchSettings,
           rng: np.random.Generator, deadline_s: float = math.inf) -> SearchOutcome:
    """BCM from `start`, then perturbation moves until `patience` in a row gain nothing."""
    terms_before = model.evaluations
    best, best_m = coordinate_descent(model, start, pairs, settings, deadline_s=deadline_s)
    descents, without_gain = 1, 0
    while without_gain < settings.patience and time.monotonic() <= deadline_s:
        moving = _move_block(rng, pairs, len(best), settings.disjoint_pairs)
        perturbed = reposition(model, best, pairs, moving, settings.new_anchor_samples, rng)
        layout, objective_m = coordinate_descent(model, perturbed, pairs, settings, deadline_s=deadline_s)
        descents += 1
        if objective_m < best_m - _GAIN_M:
            best, best_m, without_gain = layout, objective_m, 0
        else:
            without_gain += 1
    return SearchOutcome(best, best_m, descents, cut_short=without_gain < settings.patience,
                         terms=model.evaluations - terms_before)


def _move_block(rng: np.random.Generator, pairs: np.ndarray, anchors: int, disjoint_pairs: bool) -> list[int]:
    if disjoint_pairs:
        return [int(anchor) for anchor in pairs[rng.integers(len(pairs))]]
    return sorted(int(anchor) for anchor in rng.choice(anchors, 2, replace=False))
