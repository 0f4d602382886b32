"""Accuracy figures: the motion span exactly as specified, RMSE, p95, NEES."""

import numpy as np
import pytest
from scipy.stats import chi2

from uwb_eskf.core.metrics import CHI2_3DOF_95, evaluate, motion_span_s


def truth_rows():
    t = np.arange(0.0, 30.0, 0.01)
    z = np.where((t > 5.0) & (t < 25.0), 1.0, 0.05)
    return np.column_stack([t, np.zeros_like(t), np.zeros_like(t), z])


def test_motion_span_starts_2_s_after_take_off_and_ends_1_s_before_landing():
    truth = truth_rows()
    start, end = motion_span_s(truth[:, 0], truth[:, 3])
    assert start == pytest.approx(5.01 + 2.0)
    assert end == pytest.approx(24.99 - 1.0)


def test_flight_that_never_lifts_off_has_no_motion_span():
    t = np.arange(0, 10, 0.1)
    assert motion_span_s(t, np.full_like(t, 0.1)) is None


def test_constant_offset_gives_that_rmse_and_p95():
    truth = truth_rows()
    time_s = truth[::5, 0]
    estimate = truth[::5, 1:4] + np.array([0.3, 0.4, 0.0])
    report = evaluate(time_s, estimate, np.tile(np.eye(3) * 0.25, (len(time_s), 1, 1)), truth)
    assert report["rmse_m"] == pytest.approx(0.5)
    assert report["rmse_motion_m"] == pytest.approx(0.5)
    assert report["p95_error_m"] == pytest.approx(0.5)
    assert report["position_nees"]["mean"] == pytest.approx(1.0)
    assert report["diverged"] is False


def test_large_error_inside_the_motion_span_counts_as_divergence():
    truth = truth_rows()
    time_s = truth[::5, 0]
    estimate = truth[::5, 1:4].copy()
    estimate[(time_s > 10) & (time_s < 11), 0] += 3.0
    report = evaluate(time_s, estimate, np.tile(np.eye(3), (len(time_s), 1, 1)), truth)
    assert report["diverged"] is True


def test_errors_outside_the_motion_span_count_only_in_the_whole_flight_rmse():
    truth = truth_rows()
    time_s = truth[::5, 0]
    estimate = truth[::5, 1:4].copy()
    estimate[time_s < 6.0, 0] += 2.0
    report = evaluate(time_s, estimate, np.tile(np.eye(3), (len(time_s), 1, 1)), truth)
    assert report["rmse_motion_m"] == pytest.approx(0.0)
    assert report["rmse_m"] > 0.5


def test_nees_bound_is_the_95_percent_quantile_of_chi2_with_3_dof():
    # A literal in metrics (importing scipy.stats would add ≈0.5 s to every replay start).
    assert chi2.ppf(0.95, 3) == pytest.approx(CHI2_3DOF_95, rel=1e-12)
