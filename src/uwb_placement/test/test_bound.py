"""The bound: closed-form algebra, NLOS bias, observability, and agreement with a real
estimator (Gauss–Newton multilateration) in Monte-Carlo runs."""

import numpy as np
import pytest

from uwb_placement.core.bound import (
    PACKED_INDEX,
    bound_from_information,
    evaluate_bound,
    information,
    pair_rows,
    summarise,
    unit_vectors,
)
from uwb_placement.core.links import anchor_link_stats, tag_link_stats
from uwb_placement.core.pairs import pair_indices, pairs_for

SIGMA_M = 0.1
# Eight anchors at the corners of the 7 × 8 × 3 m UTIL-like hall: well conditioned inside.
CUBE_ANCHORS_M = np.array([[x, y, z] for x in (-3.0, 4.0) for y in (-4.0, 3.5) for z in (0.2, 3.0)])
ALL_PAIRS = pair_indices(pairs_for("all", range(8)), range(8))
TRIALS = 3000


def gauss_newton_errors(point_m, anchors_m, pairs, measurements, weights, iterations=8):
    """Weighted Gauss–Newton TDOA multilateration for many trials at once: (T, 3) errors."""
    estimate = np.repeat(np.asarray(point_m, float)[None] + 0.05, len(measurements), axis=0)
    i, j = pairs[:, 0], pairs[:, 1]
    for _ in range(iterations):
        offsets = estimate[:, None] - anchors_m[None]
        ranges = np.linalg.norm(offsets, axis=2)
        units = offsets / ranges[..., None]
        residuals = measurements - (ranges[:, j] - ranges[:, i])
        jacobian = units[:, j] - units[:, i]
        normal = np.einsum("tma,m,tmb->tab", jacobian, weights, jacobian)
        gradient = np.einsum("tma,m,tm->ta", jacobian, weights, residuals)
        estimate = estimate + np.linalg.solve(normal, gradient[..., None])[..., 0]
    return estimate - point_m


def simulate_tdoa(point_m, anchors_m, pairs, bias_m, std_m, rng):
    ranges = np.linalg.norm(np.asarray(point_m) - anchors_m, axis=1)
    truth = ranges[pairs[:, 1]] - ranges[pairs[:, 0]]
    return truth + bias_m + rng.normal(0.0, 1.0, (TRIALS, len(pairs))) * std_m


def test_closed_form_inverse_matches_numpy(util_arena):
    points = np.random.default_rng(0).uniform((-2, -3, 0.5), (3, 3, 2.5), (50, 3))
    rows = pair_rows(unit_vectors(points, CUBE_ANCHORS_M), tag_link_stats(util_arena, points, CUBE_ANCHORS_M),
                     anchor_link_stats(util_arena, CUBE_ANCHORS_M), ALL_PAIRS, SIGMA_M)
    packed, _ = information(rows)
    fisher = np.empty((50, 3, 3))
    for value, (a, b) in zip(packed, PACKED_INDEX, strict=True):
        fisher[:, a, b] = fisher[:, b, a] = value
    expected = np.sqrt(np.trace(np.linalg.inv(fisher), axis1=1, axis2=2))
    assert bound_from_information(packed, np.zeros((3, 50))).rmse_m == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("point_m", [(0.5, -0.25, 1.5), (-1.5, 2.0, 1.0), (2.5, -2.5, 2.2)])
def test_gauss_newton_rmse_matches_the_los_bound_within_10_percent(util_arena, point_m):
    rng = np.random.default_rng(42)
    bound = evaluate_bound(util_arena, np.array([point_m]), CUBE_ANCHORS_M, ALL_PAIRS, SIGMA_M)
    measurements = simulate_tdoa(point_m, CUBE_ANCHORS_M, ALL_PAIRS, 0.0, SIGMA_M, rng)
    errors = gauss_newton_errors(np.array(point_m), CUBE_ANCHORS_M, ALL_PAIRS, measurements,
                                 np.full(len(ALL_PAIRS), SIGMA_M**-2))
    empirical_rmse = np.sqrt((errors**2).sum(axis=1).mean())
    assert empirical_rmse == pytest.approx(bound.rmse_m[0], rel=0.10)


def test_gauss_newton_bias_under_nlos_matches_b(make_environment):
    # A metal cabinet between the tag and anchor 0 (the anchor at (-3, -4, 0.2)).
    environment = make_environment(
        rooms=[{"name": "room", "min": [-3.5, -4.5, 0.0], "max": [4.5, 4.0, 3.5]}],
        obstacles=[{"name": "cabinet", "center": [-1.0, -1.8, 0.9], "size": [0.6, 0.6, 1.0], "material": "metal"}],
        samples={"tag": {"kind": "points", "points": [[0.5, -0.25, 1.5]]}},
    )
    point = np.array([0.5, -0.25, 1.5])
    pairs = pair_indices(pairs_for("ring", range(8)), range(8))
    tag = tag_link_stats(environment, point[None], CUBE_ANCHORS_M)
    anchor = anchor_link_stats(environment, CUBE_ANCHORS_M)
    assert tag.excess_delay_m[0].tolist() == [0.375] + [0.0] * 7  # only anchor 0's link is NLOS
    rows = pair_rows(unit_vectors(point[None], CUBE_ANCHORS_M), tag, anchor, pairs, SIGMA_M)
    bound = bound_from_information(*information(rows))
    rng = np.random.default_rng(7)
    measurements = simulate_tdoa(point, CUBE_ANCHORS_M, pairs, rows.bias_m[0], rows.weights_per_m2[0] ** -0.5, rng)
    errors = gauss_newton_errors(point, CUBE_ANCHORS_M, pairs, measurements, rows.weights_per_m2[0])
    standard_error = errors.std(axis=0) / np.sqrt(TRIALS)
    assert np.linalg.norm(bound.bias_m[0]) > 0.05
    tolerance_m = 0.1 * np.linalg.norm(bound.bias_m[0]) + 4 * standard_error.max()
    assert np.abs(errors.mean(axis=0) - bound.bias_m[0]).max() < tolerance_m


def test_nlos_link_raises_the_bound(util_arena, make_environment):
    cluttered = make_environment(
        rooms=[{"name": "room", "min": [-3.5, -4.5, 0.0], "max": [4.5, 4.0, 3.5]}],
        obstacles=[{"name": "cabinet", "center": [-1.0, -1.8, 0.9], "size": [0.6, 0.6, 1.0], "material": "metal"}],
        samples={"tag": {"kind": "points", "points": [[0.5, -0.25, 1.5]]}},
    )
    point = np.array([[0.5, -0.25, 1.5]])
    free = evaluate_bound(util_arena, point, CUBE_ANCHORS_M, ALL_PAIRS, SIGMA_M).rmse_m[0]
    assert evaluate_bound(cluttered, point, CUBE_ANCHORS_M, ALL_PAIRS, SIGMA_M).rmse_m[0] > free


def test_blocking_material_drops_rows_until_unobservable(make_environment):
    # Four anchors, one of them behind a blocking shield: two of the ring's four rows are lost.
    anchors = np.array([[0.1, 0.1, 0.5], [9.9, 0.1, 2.5], [9.9, 7.9, 0.5], [0.1, 7.9, 2.5]])
    environment = make_environment(
        materials={"metal": {"blocks": True}},
        obstacles=[{"name": "shield", "center": [1.0, 1.0, 1.0], "size": [0.6, 0.6, 2.0], "material": "metal"}],
        samples={"tag": {"kind": "points", "points": [[5.0, 4.0, 1.5]]}},
    )
    pairs = pair_indices(pairs_for("ring", range(4)), range(4))
    result = evaluate_bound(environment, np.array([[5.0, 4.0, 1.5]]), anchors, pairs, SIGMA_M)
    assert not result.observable[0] and result.rmse_m[0] == np.inf


def test_coplanar_constellation_cannot_observe_a_point_in_its_plane(util_arena):
    flat = CUBE_ANCHORS_M.copy()
    flat[:, 2] = 1.5
    result = evaluate_bound(util_arena, np.array([[0.5, -0.25, 1.5]]), flat, ALL_PAIRS, SIGMA_M)
    assert not result.observable[0]


def test_summary_counts_unobservable_points_and_averages_the_rest(util_arena):
    flat = CUBE_ANCHORS_M.copy()
    flat[:, 2] = 1.5
    # In the anchors' plane, and above it off-centre (at the centre all ranges are equal).
    points = np.array([[1.5, 0.5, 1.5], [1.5, 0.5, 2.5]])
    summary = summarise(evaluate_bound(util_arena, points, flat, ALL_PAIRS, SIGMA_M))
    assert summary["unobservable_points"] == 1
    assert summary["mean_rmse_m"] > 0
    assert summary["rms_rmse_m"] == pytest.approx(summary["mean_rmse_m"])  # one observable point


def test_uniform_crb_equals_the_plain_bound_without_nlos(util_arena):
    points = np.array([[0.5, -0.25, 1.5], [2.0, 1.0, 1.0]])
    plain = evaluate_bound(util_arena, points, CUBE_ANCHORS_M, ALL_PAIRS, SIGMA_M)
    uniform = evaluate_bound(util_arena, points, CUBE_ANCHORS_M, ALL_PAIRS, SIGMA_M, uniform=True)
    np.testing.assert_allclose(uniform.rmse_m, plain.rmse_m, rtol=1e-9)


def test_uniform_crb_adds_the_bias_gradient_to_the_covariance(make_environment):
    environment = make_environment(
        rooms=[{"name": "room", "min": [-3.5, -4.5, 0.0], "max": [4.5, 4.0, 3.5]}],
        obstacles=[{"name": "cabinet", "center": [-1.0, -1.8, 0.9], "size": [0.6, 0.6, 1.0], "material": "metal"}],
        samples={"tag": {"kind": "points", "points": [[0.5, -0.25, 1.5]]}},
    )
    point, step_m = np.array([[0.5, -0.25, 1.5]]), 1e-3
    pairs = pair_indices(pairs_for("ring", range(8)), range(8))
    plain = evaluate_bound(environment, point, CUBE_ANCHORS_M, pairs, SIGMA_M)

    def bias_at(position):
        return evaluate_bound(environment, position, CUBE_ANCHORS_M, pairs, SIGMA_M).bias_m[0]

    gradient = np.stack([(bias_at(point + step) - bias_at(point - step)) / (2 * step_m)
                         for step in np.eye(3) * step_m], axis=1)
    rows = pair_rows(unit_vectors(point, CUBE_ANCHORS_M), tag_link_stats(environment, point, CUBE_ANCHORS_M),
                     anchor_link_stats(environment, CUBE_ANCHORS_M), pairs, SIGMA_M)
    weighted = rows.gradients[0] * rows.weights_per_m2[0][:, None]
    sensitivity = np.eye(3) + gradient
    covariance = sensitivity @ np.linalg.inv(weighted.T @ rows.gradients[0]) @ sensitivity.T
    expected = np.sqrt(np.trace(covariance) + plain.bias_m[0] @ plain.bias_m[0])
    uniform = evaluate_bound(environment, point, CUBE_ANCHORS_M, pairs, SIGMA_M, uniform=True)
    assert np.abs(gradient).max() > 1e-3  # the bias does change with position here
    assert uniform.rmse_m[0] == pytest.approx(expected, rel=1e-4)
    assert uniform.rmse_m[0] != pytest.approx(plain.rmse_m[0], rel=1e-4)
