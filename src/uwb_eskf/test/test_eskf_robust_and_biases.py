"""The filter's robust TDOA weight and its per-anchor Gauss–Markov range biases."""

import math

import numpy as np
import pytest

from uwb_common.core.imu import ImuNoise
from uwb_eskf.core.eskf import STATE_SIZE, AnchorBiases, ErrorStateKalmanFilter, quaternion_to_matrix

LEVER_ARM_M = (-0.01245, 0.00127, 0.0908)
ANCHOR_A, ANCHOR_B = (-3.1, -4.0, 0.2), (4.0, 3.7, 3.1)
BIASES = AnchorBiases(count=2, std_m=0.2, time_constant_s=2.0)
NOISE_M2 = 0.01


def make_filter(biases=None, variance=0.01):
    filt = ErrorStateKalmanFilter(ImuNoise(0.05, 0.005, 0.01, 0.0005), LEVER_ARM_M, anchor_biases=biases)
    filt.reset((0.5, -0.2, 1.2), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0, 0, 0), (0, 0, 0),
               np.eye(filt.size) * variance)
    return filt


def geometric_tdoa(filt):
    rotation = np.array(quaternion_to_matrix(*filt.quaternion)).reshape(3, 3)
    antenna = np.asarray(filt.position_m) + rotation @ LEVER_ARM_M
    return np.linalg.norm(antenna - ANCHOR_B) - np.linalg.norm(antenna - ANCHOR_A)


def distance_of(filt, sigmas):
    """A measurement `sigmas` Mahalanobis distances from the prediction (S from a probe)."""
    probe = make_filter()
    _, variance, _ = probe.update_tdoa(ANCHOR_A, ANCHOR_B, 0.0, NOISE_M2, rejection_threshold=0.0)
    return geometric_tdoa(filt) + sigmas * math.sqrt(variance)


@pytest.mark.parametrize(("sigmas", "weight"), [(1.0, 1.0), (2.49, 1.0), (5.0, (2.5 / 5.0) ** 2),
                                                (7.9, (2.5 / 7.9) ** 2), (8.1, 0.0)])
def test_weight_is_full_up_to_its_threshold_then_falls_as_its_square_until_the_gate(sigmas, weight):
    filt = make_filter()
    *_, got = filt.update_tdoa(ANCHOR_A, ANCHOR_B, distance_of(filt, sigmas), NOISE_M2, rejection_threshold=8.0,
                               full_weight_threshold=2.5)
    assert got == pytest.approx(weight, rel=1e-3)


def test_the_pull_of_a_residual_falls_beyond_the_full_weight_threshold():
    def correction(sigmas):
        filt = make_filter()
        before = np.array(filt.position_m)
        filt.update_tdoa(ANCHOR_A, ANCHOR_B, distance_of(filt, sigmas), NOISE_M2, rejection_threshold=50.0,
                         full_weight_threshold=2.5)
        return np.linalg.norm(np.array(filt.position_m) - before)

    assert correction(2.5) > correction(5.0) > correction(20.0)


def test_the_anchor_biases_enter_the_prediction_as_their_difference():
    filt = make_filter(BIASES)
    filt.anchor_bias_m = [0.1, 0.35]
    innovation, *_ = filt.update_tdoa(ANCHOR_A, ANCHOR_B, geometric_tdoa(filt), NOISE_M2, rejection_threshold=0.0,
                                      bias_a=0, bias_b=1)
    assert innovation == pytest.approx(-(0.35 - 0.1))


def test_an_update_corrects_the_biases_along_minus_one_and_plus_one():
    filt = make_filter(BIASES, variance=1e-8)  # position and attitude certain: only the biases can move
    filt.covariance[STATE_SIZE:, STATE_SIZE:] = np.eye(2) * 0.04
    filt.update_tdoa(ANCHOR_A, ANCHOR_B, geometric_tdoa(filt) + 0.2, NOISE_M2, rejection_threshold=1e9, bias_a=0,
                     bias_b=1)
    bias_a, bias_b = filt.anchor_bias_m
    assert bias_a == pytest.approx(-bias_b) and bias_b - bias_a == pytest.approx(0.2 * 0.08 / (0.08 + NOISE_M2))


def test_biases_decay_with_their_time_constant_and_their_variance_goes_to_the_stationary_one():
    filt = make_filter(BIASES, variance=0.0)
    filt.anchor_bias_m = [0.3, -0.3]
    for _ in range(4000):  # 4 s = 2 time constants
        filt.predict((0.0, 0.0, 9.80665), (0.0, 0.0, 0.0), 0.001)
    variance = filt.covariance[STATE_SIZE, STATE_SIZE]
    assert filt.anchor_bias_m[0] == pytest.approx(0.3 * math.exp(-2.0), rel=1e-6)
    assert variance == pytest.approx(BIASES.std_m ** 2 * (1 - math.exp(-4.0)), rel=1e-6)


def test_without_bias_states_the_filter_has_the_fifteen_imu_error_states():
    assert make_filter().size == STATE_SIZE == 15
    assert make_filter(BIASES).size == 17
