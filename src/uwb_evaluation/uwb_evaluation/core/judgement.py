"""A run judged: its estimate against the truth, and the true path against the placement bound.

Every kind of run (a recorded flight through the live graph or replayed offline, an emulated
deployment, one of several agents) ends here, so the report and its JSON compare like with
like. The span is the part of the run that is scored (a flight's motion span, an emulated
walk); inside it:

- the position error at every estimate (truth interpolated linearly to its stamp);
- the RMSE bound √M of `uwb_placement` at the true position every BOUND_SAMPLE_PERIOD_S, for
  the environment, anchors and pairs of `BoundSetup`, and the error at the same instants
  (the estimate interpolated there): the paper's point-by-point comparison along a path;
- every TDOA's residual against the truth, measured − (‖p − a_b‖ − ‖p − a_a‖) at its stamp,
  to set against the N(0, σ²) the filter assumes.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np
from scipy.stats import median_abs_deviation

from uwb_common.core.anchors import AnchorConstellation
from uwb_placement.core.bound import evaluate_bound, summarise
from uwb_placement.core.environment import Environment
from uwb_placement.core.pairs import pair_indices

BOUND_SAMPLE_PERIOD_S = 0.1
# A pair counts as measured when heard at least this share as often as the most frequent one
# (TDoA2 yields its ring plus a trickle of others when a slot is missed).
MIN_PAIR_SHARE = 0.2


@dataclass(frozen=True)
class Track:
    """Positions over time: stamps (n,) in s, ascending, and positions (n, 3) in m."""

    time_s: np.ndarray
    position_m: np.ndarray

    def __post_init__(self) -> None:
        if self.time_s.ndim != 1 or self.position_m.shape != (len(self.time_s), 3):
            raise ValueError(f"a track needs stamps (n,) and positions (n, 3), got {self.time_s.shape} "
                             f"and {self.position_m.shape}")

    def at(self, time_s: np.ndarray) -> np.ndarray:
        """Positions (len(time_s), 3) interpolated linearly (held at the ends)."""
        return np.column_stack([np.interp(time_s, self.time_s, self.position_m[:, axis]) for axis in range(3)])

    @classmethod
    def from_rows(cls, rows: np.ndarray) -> Track:
        """From rows (stamp s, x, y, z), as `Flight.truth` holds them."""
        return cls(np.asarray(rows[:, 0], float), np.asarray(rows[:, 1:4], float))


@dataclass(frozen=True)
class BoundSetup:
    """What the bound is computed for, and what the report calls it."""

    environment: Environment
    anchors: AnchorConstellation
    pairs: list[tuple[int, int]]  # anchor ids
    sigma_m: float  # LOS TDOA noise std
    label: str  # e.g. "LOS bound of the measured pairs", "the design's bound"


@dataclass
class RunJudgement:
    name: str
    group: str  # runs of one group are drawn and summarised together
    estimate: Track
    truth: Track
    span_s: tuple[float, float]
    error_time_s: np.ndarray  # estimate stamps inside the span
    error_m: np.ndarray  # ‖estimate − truth‖ there
    bound_time_s: np.ndarray  # along the true path inside the span, every BOUND_SAMPLE_PERIOD_S
    bound_m: np.ndarray  # RMSE bound there (inf: unobservable)
    error_at_bound_m: np.ndarray  # the estimate's error at the same instants
    bound: BoundSetup
    bound_statistics: dict  # uwb_placement's summary of bound_m
    tdoa_residual_m: np.ndarray  # every TDOA inside the span against the truth
    n_tdoa: int  # of the whole run, as the filter counts its rejections
    n_tdoa_rejected: int | None  # by the filter's gate (None when the run does not say)
    recoveries: list[dict] = field(default_factory=list)  # {"time_s", "cause", "action"}

    def summary(self) -> dict:
        """The run's figures, as the report's JSON holds them."""
        observable = np.isfinite(self.bound_m)
        bound = self.bound_statistics
        rmse_m = _rms(self.error_m)
        return {
            "name": self.name,
            "group": self.group,
            "span_s": list(self.span_s),
            "n_estimates_scored": int(self.error_m.size),
            "rmse_m": rmse_m,
            "p95_error_m": _percentile(self.error_m, 95),
            "max_error_m": float(self.error_m.max()) if self.error_m.size else None,
            "bound_label": self.bound.label,
            "bound_sigma_m": self.bound.sigma_m,
            "bound_pairs": [list(pair) for pair in self.bound.pairs],
            "bound_points": bound["points"],
            "bound_unobservable_points": bound["unobservable_points"],
            "bound_mean_m": bound["mean_rmse_m"],
            "bound_rms_m": bound["rms_rmse_m"],
            "bound_max_m": bound["max_rmse_m"],
            "rmse_at_bound_points_m": _rms(self.error_at_bound_m[observable]),
            # The paper's comparison: measured RMSE over the bound's RMS along the same path.
            "rmse_to_bound_ratio": (None if rmse_m is None or not bound["rms_rmse_m"]
                                    else rmse_m / bound["rms_rmse_m"]),
            **residual_statistics(self.tdoa_residual_m, self.bound.sigma_m),
            "n_tdoa": self.n_tdoa,
            "n_tdoa_rejected": self.n_tdoa_rejected,
            "recoveries": self.recoveries,
        }


def residual_statistics(residual_m: np.ndarray, sigma_m: float) -> dict:
    """Centre and spread of TDOA residuals, robust ones beside the plain: real data carry metre-level
    outliers (a packet through the floor, a wrong slot) that a plain std turns into metres."""
    if not residual_m.size:
        return {key: None for key in ("tdoa_residual_median_m", "tdoa_residual_robust_std_m",
                                      "tdoa_residual_std_m", "tdoa_residual_share_beyond_3_sigma")}
    return {
        "tdoa_residual_median_m": float(np.median(residual_m)),
        "tdoa_residual_robust_std_m": float(median_abs_deviation(residual_m, scale="normal")),
        "tdoa_residual_std_m": float(residual_m.std()),
        "tdoa_residual_share_beyond_3_sigma": float(np.mean(np.abs(residual_m) > 3.0 * sigma_m)),
    }


def measured_pairs(tdoa: np.ndarray, anchors: AnchorConstellation) -> list[tuple[int, int]]:
    """The anchor pairs (ids, ascending) a run measured regularly, from TDOA rows
    (stamp s, anchor a, anchor b, distance_diff m, variance m²)."""
    counts = Counter(tuple(sorted(map(int, row))) for row in tdoa[:, 1:3])
    if not counts:
        return []
    regular = max(counts.values()) * MIN_PAIR_SHARE
    return sorted(pair for pair, count in counts.items()
                  if count >= regular and pair[0] in anchors and pair[1] in anchors)


def tdoa_residuals_m(tdoa: np.ndarray, truth: Track, anchors: AnchorConstellation) -> np.ndarray:
    """Measured minus true distance_diff for TDOA rows whose anchors are in the constellation."""
    known = np.array([int(a) in anchors and int(b) in anchors for a, b in tdoa[:, 1:3]], bool)
    rows = tdoa[known]
    if not rows.size:
        return np.zeros(0)
    positions = truth.at(rows[:, 0])
    anchor_a = np.array([anchors.position_m(int(a)) for a in rows[:, 1]])
    anchor_b = np.array([anchors.position_m(int(b)) for b in rows[:, 2]])
    true_m = np.linalg.norm(positions - anchor_b, axis=1) - np.linalg.norm(positions - anchor_a, axis=1)
    return rows[:, 3] - true_m


def judge_run(name: str, group: str, estimate: Track, truth: Track, span_s: tuple[float, float],
              bound: BoundSetup, tdoa: np.ndarray, n_tdoa_rejected: int | None = None,
              recoveries: list[dict] | None = None) -> RunJudgement:
    """Judge `estimate` against `truth` inside `span_s`; `tdoa` rows as for `measured_pairs`."""
    start_s, end_s = span_s
    if not end_s > start_s:
        raise ValueError(f"the scored span is empty: {start_s:.3f} s to {end_s:.3f} s")
    inside = (estimate.time_s >= max(start_s, truth.time_s[0])) & (estimate.time_s <= min(end_s, truth.time_s[-1]))
    error_time_s = estimate.time_s[inside]
    error_m = np.linalg.norm(estimate.position_m[inside] - truth.at(error_time_s), axis=1)
    bound_time_s = np.arange(start_s, end_s, BOUND_SAMPLE_PERIOD_S)
    if estimate.time_s.size:  # the bound's instants where there is an estimate to compare
        bound_time_s = bound_time_s[(bound_time_s >= estimate.time_s[0]) & (bound_time_s <= estimate.time_s[-1])]
    points_m = truth.at(bound_time_s)
    rows = pair_indices(bound.pairs, bound.anchors.ids)
    bound_result = evaluate_bound(bound.environment, points_m, bound.anchors.positions_m, rows, bound.sigma_m)
    bound_m = bound_result.rmse_m
    error_at_bound_m = (np.linalg.norm(estimate.at(bound_time_s) - points_m, axis=1) if estimate.time_s.size
                        else np.full(len(bound_time_s), np.nan))
    in_span = (tdoa[:, 0] >= start_s) & (tdoa[:, 0] <= end_s)
    return RunJudgement(
        name=name, group=group, estimate=estimate, truth=truth, span_s=(float(start_s), float(end_s)),
        error_time_s=error_time_s, error_m=error_m, bound_time_s=bound_time_s, bound_m=bound_m,
        error_at_bound_m=error_at_bound_m, bound=bound, bound_statistics=summarise(bound_result),
        tdoa_residual_m=tdoa_residuals_m(tdoa[in_span], truth, bound.anchors), n_tdoa=len(tdoa),
        n_tdoa_rejected=n_tdoa_rejected, recoveries=list(recoveries or []),
    )


def group_summary(judgements: list[RunJudgement]) -> dict:
    """Per group: the runs' RMSE, its mean and spread, and the mean RMSE-to-bound ratio."""
    groups: dict[str, list[dict]] = {}
    for judgement in judgements:
        groups.setdefault(judgement.group, []).append(judgement.summary())
    result = {}
    for group, summaries in groups.items():
        rmse = np.array([s["rmse_m"] for s in summaries if s["rmse_m"] is not None])
        ratios = np.array([s["rmse_to_bound_ratio"] for s in summaries if s["rmse_to_bound_ratio"] is not None])
        result[group] = {
            "runs": [s["name"] for s in summaries],
            "mean_rmse_m": float(rmse.mean()) if rmse.size else None,
            "std_rmse_m": float(rmse.std()) if rmse.size else None,
            "mean_rmse_to_bound_ratio": float(ratios.mean()) if ratios.size else None,
        }
    return result


def _rms(values: np.ndarray) -> float | None:
    values = values[np.isfinite(values)]
    return float(np.sqrt(np.mean(values ** 2))) if values.size else None


def _percentile(values: np.ndarray, q: float) -> float | None:
    return float(np.percentile(values, q)) if values.size else None
