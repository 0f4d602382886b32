"""Accuracy and consistency of an estimated trajectory against truth (no bag I/O here)."""

from __future__ import annotations

import numpy as np

# 95% quantile of χ²(3): a consistent 3-dof position error is below it 95% of the time
# (scipy.stats.chi2.ppf(0.95, 3); scipy.stats is not imported for one number, ≈0.5 s).
CHI2_3DOF_95 = 7.814727903251178


def motion_span_s(truth_time_s: np.ndarray, truth_z_m: np.ndarray, airborne_z_m: float = 0.3,
                  start_delay_s: float = 2.0, end_advance_s: float = 1.0) -> tuple[float, float] | None:
    """From `start_delay_s` after truth z first rises above `airborne_z_m` until
    `end_advance_s` before it last falls below it; None when the flight never gets there."""
    above = np.flatnonzero(truth_z_m > airborne_z_m)
    if above.size == 0:
        return None
    start, end = truth_time_s[above[0]] + start_delay_s, truth_time_s[above[-1]] - end_advance_s
    return (float(start), float(end)) if end > start else None


def truth_at(time_s: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Truth positions (n, 3) at `time_s`, linearly interpolated from rows (stamp s, x, y, z)."""
    return np.column_stack([np.interp(time_s, truth[:, 0], truth[:, axis]) for axis in (1, 2, 3)])


def evaluate(time_s: np.ndarray, position_m: np.ndarray, position_covariance_m2: np.ndarray,
             truth: np.ndarray, divergence_error_m: float = 1.5, arrival_ns: np.ndarray | None = None,
             truth_arrival_ns: np.ndarray | None = None) -> dict:
    """Errors of estimates (n,) / (n, 3) / (n, 3, 3) against truth rows (stamp s, x, y, z).

    Truth is interpolated linearly to the estimate stamps; estimates outside the truth's
    time range are not scored. `diverged` means an error above `divergence_error_m` inside
    the motion span (or no estimate there at all). A recording whose stamps jump back (a
    clock reset) is scored stretch by stretch: the truth is cut where its stamps go back, and
    each estimate is compared with the stretch recorded when its IMU sample arrived
    (`arrival_ns`, `truth_arrival_ns`: the log times of the estimates and the truth rows).
    """
    scored = [_score_stretch(time_s[rows], position_m[rows], position_covariance_m2[rows], truth[stretch])
              for rows, stretch in _stretches(time_s, truth, arrival_ns, truth_arrival_ns)]
    error_norm = np.concatenate([np.linalg.norm(error, axis=1) for error, _, _, _ in scored])
    nees = np.concatenate([nees for _, nees, _, _ in scored])
    in_motion = np.concatenate([in_motion for _, _, in_motion, _ in scored])
    motion_error = error_norm[in_motion]
    return {
        "n_scored": len(error_norm),
        "rmse_m": _rms(error_norm),
        "motion_spans_s": [list(span) for _, _, _, span in scored if span is not None],
        "rmse_motion_m": _rms(motion_error),
        "p95_error_m": float(np.percentile(motion_error, 95)) if motion_error.size else None,
        "max_error_motion_m": float(motion_error.max()) if motion_error.size else None,
        "diverged": bool(motion_error.size == 0 or motion_error.max() > divergence_error_m),
        "position_nees": _nees_stats(nees[in_motion] if in_motion.any() else nees),
    }


def _stretches(time_s: np.ndarray, truth: np.ndarray, arrival_ns: np.ndarray | None,
               truth_arrival_ns: np.ndarray | None) -> list[tuple[np.ndarray, slice]]:
    """(estimate indices, truth rows) of each stretch between backward jumps of the truth's stamps."""
    starts = np.concatenate([[0], np.flatnonzero(np.diff(truth[:, 0]) < 0) + 1])
    if len(starts) == 1 or arrival_ns is None or truth_arrival_ns is None:
        return [(np.arange(len(time_s)), slice(None))]
    # An estimate belongs to the last stretch that had started when its IMU sample arrived.
    stretch_of = np.maximum(np.searchsorted(truth_arrival_ns[starts], arrival_ns, side="right") - 1, 0)
    ends = [*starts[1:].tolist(), len(truth)]
    return [(np.flatnonzero(stretch_of == k), slice(start, end))
            for k, (start, end) in enumerate(zip(starts.tolist(), ends, strict=True))]


def _score_stretch(time_s: np.ndarray, position_m: np.ndarray, covariance: np.ndarray, truth: np.ndarray):
    """(error (n, 3) m, NEES (n,), in the motion span (n,), motion span) of the estimates inside
    the truth's time range."""
    inside = (time_s >= truth[0, 0]) & (time_s <= truth[-1, 0])
    time_s, position_m, covariance = time_s[inside], position_m[inside], covariance[inside]
    error = position_m - truth_at(time_s, truth)
    nees = np.einsum("ni,ni->n", error, np.linalg.solve(covariance, error[:, :, None])[:, :, 0])
    span = motion_span_s(truth[:, 0], truth[:, 3])
    in_motion = np.zeros(len(time_s), bool) if span is None else (time_s >= span[0]) & (time_s <= span[1])
    return error, nees, in_motion, span


def _rms(values: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(values ** 2))) if values.size else None


def _nees_stats(nees: np.ndarray) -> dict:
    if nees.size == 0:
        return {"mean": None, "median": None, "fraction_within_95": None}
    return {"mean": float(nees.mean()), "median": float(np.median(nees)),
            "fraction_within_95": float(np.mean(nees <= CHI2_3DOF_95)), "dof": 3}
