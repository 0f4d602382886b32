"""The optimizer's objective: link tables between mounting candidates and sample points.

𝓜 = Σ_p w_p · min(√M(p), cap) over the sample points p with weights w_p summing to 1
(samples.SampleSelection: uniform for one set, each set its share for several); an
unobservable point counts as `cap_m` so one bad point cannot dominate the mean.

LOS/NLOS of every (candidate, sample point) and (candidate, candidate) link is computed once
here. Scoring a block move (some anchors moved to each of S options) sums the information
of the pairs that do not move once, then adds each moving pair's rows for all options in
one vectorised pass, component by component (no (N, S, M, 3) temporaries).

The model pickles without its checkpoint, so worker processes can receive it; after
`share_tables` it pickles as the paths of its tables, which the workers map read-only: one
copy in memory whatever the number of workers, and nothing large to send them.
"""

from __future__ import annotations

import pathlib
from collections.abc import Callable

import numpy as np

from uwb_placement.core.bound import (
    PACKED_INDEX,
    BoundResult,
    PairRows,
    bound_from_information,
    information,
    pair_rows,
    rmse_from_information,
    unit_vectors,
)
from uwb_placement.core.environment import Environment
from uwb_placement.core.links import LinkStats, anchor_link_stats, tag_link_stats

# Work arrays of one vectorised scoring call stay below this many float64 values.
_CHUNK_VALUES = 3_000_000
# The link tables are built this many (point, candidate) links at a time: the obstruction
# tests' temporaries (≈ 90 + 14 per obstruction bytes a link) stay near 50 MB.
_BUILD_BLOCK_LINKS = 400_000
# Work arrays of scoring per (point, option): J (6), g (3) and the moving pair's rows.
_VALUES_PER_TERM = 24

Checkpoint = Callable[[], None]
_LINK_FIELDS = ("excess_delay_m", "variance_m2", "blocked")  # LinkStats.arrays() order
# Shared with the workers as files: everything sized by the points (a goal's 20,000 points and
# their weights pickle to 640 kB, which a worker spawning would read only once started: the
# caller's write would wait for its interpreter to start, a second or more, deaf to a cancel).
_POINT_ARRAYS = ("samples_m", "point_weights")
_TABLE_NAMES = ("unit_components", *(f"{prefix}_{field}" for prefix in ("tag", "anchor") for field in _LINK_FIELDS),
                *_POINT_ARRAYS)


def _no_checkpoint() -> None:
    pass


class PlacementModel:
    """Link tables between mounting candidates and sample points, and the objective on them.

    `checkpoint()` is called between pieces of work (table blocks, scoring chunks); it may
    raise to stop. `evaluations` counts the (point, candidate, moving pair) terms scored.
    `point_weights` (N,) sum to 1; default: every point alike.
    """

    def __init__(self, environment: Environment, samples_m: np.ndarray, candidates_m: np.ndarray,
                 sigma_m: float, cap_m: float, checkpoint: Checkpoint | None = None,
                 point_weights: np.ndarray | None = None) -> None:
        self.samples_m = np.asarray(samples_m, float).reshape(-1, 3)
        self.candidates_m = np.asarray(candidates_m, float).reshape(-1, 3)
        if not len(self.samples_m):
            raise ValueError("the sample set is empty")
        self.point_weights = (np.full(len(self.samples_m), 1.0 / len(self.samples_m)) if point_weights is None
                              else np.asarray(point_weights, float))
        self.sigma_m, self.cap_m = sigma_m, cap_m
        self.checkpoint = checkpoint or _no_checkpoint
        self.evaluations = 0
        self.unit_components, self.tag_links = self._tag_tables(environment)
        self.anchor_links = anchor_link_stats(environment, self.candidates_m)

    def __getstate__(self) -> dict:
        state = {**self.__dict__, "checkpoint": _no_checkpoint}
        if getattr(self, "table_directory", None) is not None:
            state.update(dict.fromkeys(("unit_components", "tag_links", "anchor_links", *_POINT_ARRAYS)))
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        if state.get("table_directory") is not None:
            tables = {name: np.load(pathlib.Path(self.table_directory) / f"{name}.npy", mmap_mode="r")
                      for name in _TABLE_NAMES}
            self.unit_components, self.samples_m, self.point_weights = (
                tables["unit_components"], *(tables[name] for name in _POINT_ARRAYS))
            self.tag_links = LinkStats(*(tables[f"tag_{field}"] for field in _LINK_FIELDS))
            self.anchor_links = LinkStats(*(tables[f"anchor_{field}"] for field in _LINK_FIELDS))

    def share_tables(self, directory: pathlib.Path) -> None:
        """Writes the tables to `directory`; from now on the model pickles as their paths."""
        tables = {"unit_components": self.unit_components, "samples_m": self.samples_m,
                  "point_weights": self.point_weights}
        for prefix, links in (("tag", self.tag_links), ("anchor", self.anchor_links)):
            tables.update({f"{prefix}_{field}": array for field, array in zip(_LINK_FIELDS, links.arrays(),
                                                                              strict=True)})
        for name in _TABLE_NAMES:
            np.save(pathlib.Path(directory) / f"{name}.npy", tables[name])
        self.table_directory = str(directory)

    @property
    def units(self) -> np.ndarray:
        """(N, K, 3) unit vectors from each candidate to each point (a view of the components)."""
        return np.moveaxis(self.unit_components, 0, -1)

    def _tag_tables(self, environment: Environment) -> tuple[np.ndarray, LinkStats]:
        """Unit vectors as components (3, N, K) and anchor–tag link statistics (N, K), built a
        block of points at a time into their final arrays (no second copy, bounded temporaries)."""
        shape = (len(self.samples_m), len(self.candidates_m))
        components = np.empty((3, *shape))
        tag = LinkStats(np.empty(shape), np.empty(shape), np.empty(shape, bool))
        block = max(1, _BUILD_BLOCK_LINKS // max(shape[1], 1))
        for start in range(0, shape[0], block):
            self.checkpoint()
            points = self.samples_m[start:start + block]
            components[:, start:start + block] = np.moveaxis(unit_vectors(points, self.candidates_m), -1, 0)
            stats = tag_link_stats(environment, points, self.candidates_m)
            for table, values in zip(tag.arrays(), stats.arrays(), strict=True):
                table[start:start + block] = values
        return components, tag

    def rows(self, candidate_pairs: np.ndarray) -> PairRows:
        """Rows for pairs of candidate rows, any leading shape (..., 2) → (N, ..., )."""
        shape = (len(self.samples_m), *candidate_pairs.shape[:-1])
        rows = pair_rows(self.units, self.tag_links, self.anchor_links, candidate_pairs.reshape(-1, 2), self.sigma_m)
        return PairRows(rows.gradients.reshape(*shape, 3), rows.weights_per_m2.reshape(shape),
                        rows.bias_m.reshape(shape))

    def bound(self, layout: np.ndarray, pairs: np.ndarray) -> BoundResult:
        return bound_from_information(*information(self.rows(layout[pairs])))

    def capped_rmse(self, layout: np.ndarray, pairs: np.ndarray) -> np.ndarray:
        """(N,) the bound at each point, capped."""
        return np.minimum(self.bound(layout, pairs).rmse_m, self.cap_m)

    def objective(self, layout: np.ndarray, pairs: np.ndarray) -> float:
        return float(self.point_weights @ self.capped_rmse(layout, pairs))

    def score_variants(self, layout: np.ndarray, pairs: np.ndarray, moving: list[int], options: np.ndarray):
        """𝓜 for each row of `options` (S, len(moving)) put in place of the `moving` anchors.

        Options that put two anchors on one candidate score inf.
        """
        options = np.asarray(options).reshape(len(options), len(moving))
        involves = np.isin(pairs, moving).any(axis=1)
        fixed_fisher, fixed_projection = information(self.rows(layout[pairs[~involves]]))
        moving_pairs = pairs[involves]
        scores = np.empty(len(options))
        terms_per_option = len(self.samples_m) * max(len(moving_pairs), 1)
        chunk = max(1, _CHUNK_VALUES // (len(self.samples_m) * _VALUES_PER_TERM))
        for start in range(0, len(options), chunk):
            self.checkpoint()
            variants = np.repeat(layout[None], len(options[start:start + chunk]), axis=0)
            variants[:, moving] = options[start:start + chunk]
            self.evaluations += len(variants) * terms_per_option
            fisher = [np.repeat(entry[:, None], len(variants), axis=1) for entry in fixed_fisher]
            projection = [np.repeat(entry[:, None], len(variants), axis=1) for entry in fixed_projection]
            for first, second in moving_pairs:
                self._add_pair_information(variants[:, first], variants[:, second], fisher, projection)
            rmse = rmse_from_information(fisher, projection)
            scores[start:start + chunk] = self.point_weights @ np.minimum(rmse, self.cap_m)
        scores[_reuses_a_candidate(layout, moving, options)] = np.inf
        return scores

    def _add_pair_information(self, first: np.ndarray, second: np.ndarray, fisher: list, projection: list) -> None:
        """Adds w h hᵀ and w h δ of pair (first[s], second[s]) for every option s, in place
        (bound.pair_rows, component by component)."""
        tag, anchor = self.tag_links, self.anchor_links
        i, j = _column_index(first, len(self.candidates_m)), _column_index(second, len(self.candidates_m))
        gradients = [axis[:, j] - axis[:, i] for axis in self.unit_components]
        blocked = tag.blocked[:, i] | tag.blocked[:, j] | anchor.blocked[first, second]
        variance = self.sigma_m**2 + tag.variance_m2[:, i] + tag.variance_m2[:, j] + anchor.variance_m2[first, second]
        weights = np.where(blocked, 0.0, 1.0 / variance)
        bias = tag.excess_delay_m[:, j] - tag.excess_delay_m[:, i]
        weighted = [weights * gradient for gradient in gradients]
        for entry, (a, b) in zip(fisher, PACKED_INDEX, strict=True):
            entry += weighted[a] * gradients[b]
        for entry, component in zip(projection, weighted, strict=True):
            entry += component * bias


def _column_index(rows: np.ndarray, candidates: int):
    """An index of table columns for candidate rows (S,): a slice where the rows are every
    candidate in order, one column where they are all the same (broadcast), else the rows.
    A BCM step moves one anchor to every candidate against a fixed partner: both gathers
    become views."""
    if len(rows) == candidates and rows[0] == 0 and (np.diff(rows) == 1).all():
        return slice(None)
    if (rows == rows[0]).all():
        return slice(int(rows[0]), int(rows[0]) + 1)
    return rows


def _reuses_a_candidate(layout: np.ndarray, moving: list[int], options: np.ndarray) -> np.ndarray:
    """(S,) bool: the option puts a moving anchor where another anchor is (or two on one)."""
    fixed = np.delete(layout, moving)
    clash = np.isin(options, fixed).any(axis=1)
    if options.shape[1] > 1:
        ordered = np.sort(options, axis=1)
        clash |= (np.diff(ordered, axis=1) == 0).any(axis=1)
    return clash
