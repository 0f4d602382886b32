"""Robust, bounded TDOA multilateration: the position fix that (re)initialises the filter.

Unbounded least squares on TDOA can settle on a mirror solution far outside the anchors
(z = 9 m was seen on real data), and ground-phase data is off by metres; so the solve is
bounded to a workspace box, uses a soft-L1 loss, starts from several points, and the fix
says how many measurements it explains so that the caller can refuse a bad one.

The solver is scipy's bounded trust-region least squares with the analytic Jacobian (the
estimator re-solves during every lock-out episode; finite differences made a fix ≈5× dearer).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares


@dataclass(frozen=True)
class PositionFix:
    position_m: np.ndarray  # (3,)
    inlier_fraction: float  # share of |residual| ≤ inlier_threshold_m
    n_pairs: int  # distinct anchor pairs among the inliers
    covariance_m2: np.ndarray  # (3, 3), from the inliers' Jacobian and the noise variance


def tdoa_residuals_m(position_m: np.ndarray, anchor_a_m: np.ndarray, anchor_b_m: np.ndarray,
                     distance_diff_m: np.ndarray) -> np.ndarray:
    predicted = np.linalg.norm(position_m - anchor_b_m, axis=1) - np.linalg.norm(position_m - anchor_a_m, axis=1)
    return distance_diff_m - predicted


def multilaterate(anchor_a_m: np.ndarray, anchor_b_m: np.ndarray, distance_diff_m: np.ndarray,
                  pairs: np.ndarray, workspace_min_m: np.ndarray, workspace_max_m: np.ndarray,
                  inlier_threshold_m: float, noise_std_m: float, start_m: np.ndarray | None = None,
                  enough_inlier_fraction: float = 1.0) -> PositionFix | None:
    """Best bounded fix of n ≥ 4 TDOA measurements, or None when there are too few.

    `pairs` (n, 2) holds each measurement's anchor ids (a, b). `start_m`, when given (the
    tracked position, or the last fix), is tried first. The first solution that explains
    `enough_inlier_fraction` of the measurements is taken without trying the other starts:
    with good data a fix then costs one solve instead of five (each ≈ 2 ms, in the live
    node's callback); with bad data every start is tried and the best one returned.
    """
    if len(distance_diff_m) < 4:
        return None
    low, high = np.asarray(workspace_min_m, float), np.asarray(workspace_max_m, float)
    centre, half = 0.5 * (low + high), 0.5 * (high - low)

    def residuals(position: np.ndarray) -> np.ndarray:
        return tdoa_residuals_m(position, anchor_a_m, anchor_b_m, distance_diff_m)

    def jacobian(position: np.ndarray) -> np.ndarray:
        return _residual_jacobian(position, anchor_a_m, anchor_b_m)

    def inlier_fraction(position: np.ndarray) -> float:
        return float(np.mean(np.abs(residuals(position)) <= inlier_threshold_m))

    starts = list(centre + _START_OFFSETS * half)
    if start_m is not None:
        margin = 1e-3 * half  # least_squares wants a start strictly inside the bounds
        starts.insert(0, np.clip(start_m, low + margin, high - margin))
    best = None
    for start in starts:
        solution = least_squares(residuals, start, jac=jacobian, bounds=(low, high), loss="soft_l1",
                                 f_scale=inlier_threshold_m, method="dogbox", max_nfev=50, xtol=_TOLERANCE,
                                 ftol=_TOLERANCE, gtol=_TOLERANCE)
        if best is None or solution.cost < best.cost:
            best = solution
        if inlier_fraction(solution.x) >= enough_inlier_fraction:
            best = solution
            break
    position = best.x
    final = residuals(position)
    inliers = np.abs(final) <= inlier_threshold_m
    return PositionFix(
        position_m=position,
        inlier_fraction=float(np.mean(inliers)),
        n_pairs=len(np.unique(pairs[inliers], axis=0)),
        covariance_m2=_fix_covariance(jacobian(position)[inliers], noise_std_m),
    )


def _residual_jacobian(position, anchor_a_m, anchor_b_m) -> np.ndarray:
    """∂r/∂p = −(u_b − u_a)ᵀ per row, u the unit vector from the anchor to p."""
    to_a, to_b = position - anchor_a_m, position - anchor_b_m
    return to_a / np.linalg.norm(to_a, axis=1, keepdims=True) - to_b / np.linalg.norm(to_b, axis=1, keepdims=True)


def _fix_covariance(jacobian: np.ndarray, noise_std_m: float) -> np.ndarray:
    """(JᵀJ)⁻¹σ² of the inliers; when they leave a direction unobserved (too few, or a
    near-singular geometry), a covariance that says "position unknown" instead of a huge
    or negative one from inverting noise."""
    information = jacobian.T @ jacobian
    if jacobian.shape[0] < 3 or np.linalg.cond(information) > _MAX_CONDITION_NUMBER:
        return np.eye(3) * _UNOBSERVED_STD_M ** 2
    return np.linalg.inv(information) * noise_std_m * noise_std_m


# Relative tolerances of the solve: a fix is refined by the filter afterwards, so a tenth of
# a millimetre is plenty, and scipy's 1e-8 defaults cost a third more evaluations.
_TOLERANCE = 1e-3
_MAX_CONDITION_NUMBER = 1e8
_UNOBSERVED_STD_M = 10.0  # larger than any room the anchors span


# Starts, in half-sizes of the box from its centre: the centre, and halfway towards two
# opposite vertical edges a quarter of the way up (strictly inside the bounds, as
# least_squares requires). Five starts (all four edges) gave the same fixes on every shipped
# flight at 5/3 of the cost.
_START_OFFSETS = np.array([
    [0.0, 0.0, 0.0], [0.5, 0.5, -0.5], [-0.5, -0.5, -0.5],
])
