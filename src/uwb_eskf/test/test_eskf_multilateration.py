"""Robust bounded multilateration: exact on clean data, bounded, tolerant of outliers."""

import numpy as np

from uwb_eskf.core.multilateration import multilaterate, tdoa_residuals_m


def measurements(anchor_positions, position, rng, std=0.0, pairs=None):
    ids = sorted(anchor_positions)
    pairs = pairs or [(a, b) for a in ids for b in ids if a != b]
    a = np.array([anchor_positions[i] for i, _ in pairs])
    b = np.array([anchor_positions[j] for _, j in pairs])
    diff = np.linalg.norm(position - b, axis=1) - np.linalg.norm(position - a, axis=1) + rng.normal(0, std, len(pairs))
    return a, b, diff, np.array(pairs)


def workspace(anchors):
    return anchors.positions_m.min(axis=0) - 0.5, anchors.positions_m.max(axis=0) + 0.5


def test_clean_measurements_give_the_true_position(anchors, anchor_positions):
    truth = np.array([1.0, -0.5, 1.4])
    a, b, diff, pairs = measurements(anchor_positions, truth, np.random.default_rng(0))
    fix = multilaterate(a, b, diff, pairs, *workspace(anchors), 0.3, 0.1)
    assert np.allclose(fix.position_m, truth, atol=1e-4)
    assert fix.inlier_fraction == 1.0
    assert fix.n_pairs == len(pairs)


def test_gross_outliers_do_not_move_the_fix(anchors, anchor_positions):
    rng = np.random.default_rng(1)
    truth = np.array([-1.0, 2.0, 0.8])
    a, b, diff, pairs = measurements(anchor_positions, truth, rng, std=0.05)
    diff[::7] += rng.choice([-3.0, 3.0], len(diff[::7]))
    fix = multilaterate(a, b, diff, pairs, *workspace(anchors), 0.3, 0.1)
    assert np.linalg.norm(fix.position_m - truth) < 0.15
    assert 0.75 < fix.inlier_fraction < 0.95


def test_fix_stays_inside_the_workspace_even_for_inconsistent_data(anchors, anchor_positions):
    rng = np.random.default_rng(2)
    a, b, diff, pairs = measurements(anchor_positions, np.array([0.0, 0.0, 1.0]), rng)
    diff = rng.normal(0, 3.0, len(diff))
    low, high = workspace(anchors)
    fix = multilaterate(a, b, diff, pairs, low, high, 0.3, 0.1)
    assert np.all(fix.position_m >= low) and np.all(fix.position_m <= high)
    assert fix.inlier_fraction < 0.5


def test_fewer_than_four_measurements_give_no_fix(anchors, anchor_positions):
    three_pairs = [(0, 1), (1, 2), (2, 3)]
    a, b, diff, pairs = measurements(anchor_positions, np.zeros(3), np.random.default_rng(3), pairs=three_pairs)
    assert multilaterate(a, b, diff, pairs, *workspace(anchors), 0.3, 0.1) is None


def test_residuals_are_measured_minus_predicted(anchor_positions):
    a, b, diff, _ = measurements(anchor_positions, np.array([0.5, 0.5, 1.0]), np.random.default_rng(4))
    assert np.allclose(tdoa_residuals_m(np.array([0.5, 0.5, 1.0]), a, b, diff + 0.2), 0.2)
