"""The TDOA accuracy bound with NLOS bias, vectorised over points.

For point p and anchors a_k, a pair (i, j) contributes the row h_ij = (u_j − u_i)ᵀ with
u_k = (p − a_k)/‖p − a_k‖, the noise variance σ_ij² = σ² + s²(i,tag) + s²(j,tag) + s²(i,j)
and the bias δ_ij = μ(j,tag) − μ(i,tag) (links and materials: links.py). Rows whose links
are blocked are dropped. With weights w = 1/σ_ij²:

- Fisher information J = Σ w h hᵀ (3×3), bias of a LOS-assuming estimator (first order)
  b = J⁻¹ Σ w h δ;
- *(choice)* M(p) = Tr(J⁻¹) + ‖b‖², RMSE bound √M, by default. The uniform CRB of Eldar,
  M = Tr((I + D) J⁻¹ (I + D)ᵀ) + ‖b‖² with the bias gradient D = ∂b/∂p, is an option
  (`uniform=True`): D by central differences with every link's LOS/NLOS state held as at
  p (δ is piecewise constant; D only carries b's change through the geometry). The
  optimizer always uses the default.
- *(choice)* Rows are independent (R diagonal), also for ring and all-pairs sets where
  pairs share an anchor; the correlation through a common arrival time is ignored.
- *(choice)* δ comes from the anchor–tag links only; the anchor–anchor link adds variance.
- A point is unobservable when J is (numerically) singular: fewer than three usable rows
  or coplanar gradients. Its bound is reported as infinite.

The 3×3 inverse is in closed form (cofactors / determinant) over all points at once, on
J's six distinct entries.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uwb_placement.core.environment import Environment
from uwb_placement.core.links import LinkStats, anchor_link_stats, tag_link_stats

# J is treated as singular when det(J) / (Tr J / 3)³ falls below this (≈ condition number 1e8).
SINGULAR_RELATIVE_DETERMINANT = 1e-8
# Central-difference step of the bias gradient (m).
BIAS_GRADIENT_STEP_M = 1e-4
# Entries of the symmetric J kept by `information`, in order.
PACKED_INDEX = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


@dataclass(frozen=True)
class PairRows:
    """Per point and pair: gradient rows (..., M, 3), weights (..., M), biases (..., M)."""

    gradients: np.ndarray
    weights_per_m2: np.ndarray
    bias_m: np.ndarray


@dataclass(frozen=True)
class BoundResult:
    """Per point: RMSE bound √M (m, inf when unobservable), bias b, observability."""

    rmse_m: np.ndarray
    bias_m: np.ndarray  # (N, 3)
    observable: np.ndarray


def unit_vectors(points_m: np.ndarray, anchors_m: np.ndarray) -> np.ndarray:
    """(N, K, 3) unit vectors from each anchor to each point."""
    offsets = np.asarray(points_m, float)[:, None, :] - np.asarray(anchors_m, float)[None, :, :]
    distances = np.linalg.norm(offsets, axis=2, keepdims=True)
    return offsets / np.maximum(distances, 1e-9)


def pair_rows(units: np.ndarray, tag: LinkStats, anchor: LinkStats, pairs: np.ndarray, sigma_m: float) -> PairRows:
    """Rows of every pair (i, j) = pairs[m] at every point, from per-link statistics.

    `units` (N, K, 3), `tag` (N, K), `anchor` (K, K), `pairs` (M, 2) anchor rows.
    """
    i, j = pairs[:, 0], pairs[:, 1]
    variance = sigma_m**2 + tag.variance_m2[:, i] + tag.variance_m2[:, j] + anchor.variance_m2[i, j]
    usable = ~(tag.blocked[:, i] | tag.blocked[:, j] | anchor.blocked[i, j])
    return PairRows(
        gradients=units[:, j] - units[:, i],
        weights_per_m2=np.where(usable, 1.0 / variance, 0.0),
        bias_m=tag.excess_delay_m[:, j] - tag.excess_delay_m[:, i],
    )


def information(rows: PairRows) -> tuple[np.ndarray, np.ndarray]:
    """J = Σ w h hᵀ and g = Σ w h δ, summed over the pair axis.

    J is packed as its upper triangle (6, ...) = (J00, J01, J02, J11, J12, J22) and g as
    (3, ...): one contiguous array per component keeps the element-wise algebra fast.
    """
    gradients = np.moveaxis(rows.gradients, -1, 0)
    weighted_bias = rows.weights_per_m2 * rows.bias_m
    fisher = np.stack([(gradients[a] * gradients[b] * rows.weights_per_m2).sum(axis=-1) for a, b in PACKED_INDEX])
    projection = np.stack([(gradients[a] * weighted_bias).sum(axis=-1) for a in range(3)])
    return fisher, projection


def _inverse_parts(fisher: np.ndarray):
    """Cofactors (c00, c01, c02, c11, c12, c22), observability and 1/det of packed J (6, ...)."""
    a, b, c, d, e, f = fisher
    cofactors = (d * f - e * e, c * e - b * f, b * e - c * d, a * f - c * c, b * c - a * e, a * d - b * b)
    determinant = a * cofactors[0] + b * cofactors[1] + c * cofactors[2]
    mean_diagonal = (a + d + f) / 3.0
    # x·x·x, not x**3: numpy's float power is several times slower, and this runs per scored layout.
    observable = determinant > SINGULAR_RELATIVE_DETERMINANT * np.maximum(
        mean_diagonal * mean_diagonal * mean_diagonal, 1e-300)
    return cofactors, observable, 1.0 / np.where(observable, determinant, 1.0)


def _bias(cofactors, inverse_determinant: np.ndarray, projection: np.ndarray) -> tuple[np.ndarray, ...]:
    """b = J⁻¹ g, component by component."""
    c00, c01, c02, c11, c12, c22 = cofactors
    g0, g1, g2 = projection
    return ((c00 * g0 + c01 * g1 + c02 * g2) * inverse_determinant,
            (c01 * g0 + c11 * g1 + c12 * g2) * inverse_determinant,
            (c02 * g0 + c12 * g1 + c22 * g2) * inverse_determinant)


def rmse_from_information(fisher: np.ndarray, projection: np.ndarray) -> np.ndarray:
    """√(Tr J⁻¹ + ‖J⁻¹ g‖²) for packed J and g (inf where unobservable): `bound_from_information`'s
    RMSE alone, without the arrays a scoring call does not need."""
    cofactors, observable, inverse_determinant = _inverse_parts(fisher)
    b0, b1, b2 = _bias(cofactors, inverse_determinant, projection)
    mse = (cofactors[0] + cofactors[3] + cofactors[5]) * inverse_determinant + b0 * b0 + b1 * b1 + b2 * b2
    return np.where(observable, np.sqrt(np.maximum(mse, 0.0)), np.inf)


def bound_from_information(fisher: np.ndarray, projection: np.ndarray,
                           bias_gradient: np.ndarray | None = None) -> BoundResult:
    """√(Tr J⁻¹ + ‖J⁻¹ g‖²) for packed J (6, ...) and g (3, ...) (see `information`).

    With `bias_gradient` D (..., 3, 3), D[..., a, k] = ∂b_a/∂p_k, the trace term becomes
    Tr((I + D) J⁻¹ (I + D)ᵀ) (the uniform CRB).
    """
    cofactors, observable, inverse_determinant = _inverse_parts(fisher)
    c00, c01, c02, c11, c12, c22 = cofactors
    trace_inverse = (c00 + c11 + c22) * inverse_determinant
    bias = np.stack(_bias(cofactors, inverse_determinant, projection), axis=-1)
    if bias_gradient is not None:
        inverse = np.stack((np.stack((c00, c01, c02), -1), np.stack((c01, c11, c12), -1),
                            np.stack((c02, c12, c22), -1)), -2) * inverse_determinant[..., None, None]
        sensitivity = np.eye(3) + np.nan_to_num(bias_gradient)
        trace_inverse = np.einsum("...ab,...bc,...ac->...", sensitivity, inverse, sensitivity)
    mse = trace_inverse + (bias * bias).sum(axis=-1)
    return BoundResult(
        rmse_m=np.where(observable, np.sqrt(np.maximum(mse, 0.0)), np.inf),
        bias_m=np.where(observable[..., None], bias, np.nan),
        observable=observable,
    )


# TDOA noise std a bound can be asked for (m): a DW1000 measures to centimetres, nothing
# localises with metres of noise, and squares of values outside overflow or underflow.
SIGMA_RANGE_M = (1e-4, 10.0)


def check_sigma(sigma_m: float) -> float:
    """`sigma_m` when it is a finite TDOA noise std within SIGMA_RANGE_M, else ValueError."""
    low, high = SIGMA_RANGE_M
    if not (isinstance(sigma_m, (int, float)) and math.isfinite(sigma_m) and low <= sigma_m <= high):
        raise ValueError(f"sigma (the LOS TDOA noise std) must be within [{low:g}, {high:g}] m, got {sigma_m!r}")
    return float(sigma_m)


def evaluate_bound(environment: Environment, points_m: np.ndarray, anchors_m: np.ndarray, pairs: np.ndarray,
                   sigma_m: float, uniform: bool = False) -> BoundResult:
    """The bound at every point for anchors (K, 3) and pairs (M, 2) of anchor rows.

    `uniform`: the uniform CRB (bias gradient included, see the module docstring).
    """
    check_sigma(sigma_m)
    points, anchors = np.asarray(points_m, float).reshape(-1, 3), np.asarray(anchors_m, float).reshape(-1, 3)
    pairs = np.asarray(pairs, int).reshape(-1, 2)
    tag, anchor = tag_link_stats(environment, points, anchors), anchor_link_stats(environment, anchors)

    def information_at(positions_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return information(pair_rows(unit_vectors(positions_m, anchors), tag, anchor, pairs, sigma_m))

    fisher, projection = information_at(points)
    if not uniform:
        return bound_from_information(fisher, projection)
    steps = np.eye(3) * BIAS_GRADIENT_STEP_M
    gradient = np.stack([(bound_from_information(*information_at(points + step)).bias_m
                          - bound_from_information(*information_at(points - step)).bias_m)
                         / (2.0 * BIAS_GRADIENT_STEP_M) for step in steps], axis=-1)
    return bound_from_information(fisher, projection, bias_gradient=gradient)


def summarise(result: BoundResult) -> dict:
    """Mean and RMS bound over observable points, its distribution, unobservable count (for
    reports). The RMS is the figure to set against a measured RMSE over the same points."""
    finite = result.rmse_m[result.observable]
    percentiles = np.percentile(finite, [5, 25, 50, 75, 95]) if finite.size else np.full(5, np.nan)
    return {
        "points": int(result.rmse_m.size),
        "unobservable_points": int((~result.observable).sum()),
        "mean_rmse_m": float(finite.mean()) if finite.size else None,
        "rms_rmse_m": float(np.sqrt(np.mean(finite ** 2))) if finite.size else None,
        "max_rmse_m": float(finite.max()) if finite.size else None,
        "percentiles_rmse_m": {f"p{q}": (float(v) if finite.size else None)
                               for q, v in zip((5, 25, 50, 75, 95), percentiles, strict=True)},
    }
