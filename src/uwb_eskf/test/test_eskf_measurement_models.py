"""A new sensor is one measurement model given to `ErrorStateKalmanFilter.update`: the filter's
gating, weighting and Kalman update serve it as they serve the TDOA."""

import numpy as np
import pytest

from uwb_common.core.imu import ImuNoise
from uwb_eskf.core.eskf import AnchorBiases, ErrorState, ErrorStateKalmanFilter

POSITION_VARIANCE_M2 = 0.04
BAROMETER_VARIANCE_M2 = 0.01
Z = ErrorState.POSITION.start + 2


def barometer_height(filt: ErrorStateKalmanFilter, jacobian: np.ndarray) -> float:
    """A barometer's height above the map origin (m): the IMU's z, a unit Jacobian entry."""
    jacobian[Z] = 1.0
    return filt.position_m[2]


def make_filter(biases: AnchorBiases | None = None) -> ErrorStateKalmanFilter:
    filt = ErrorStateKalmanFilter(ImuNoise(0.05, 0.005, 0.01, 0.0005), (0.0, 0.0, 0.09), anchor_biases=biases)
    filt.reset((0.5, -0.2, 1.2), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0, 0, 0), (0, 0, 0),
               np.eye(filt.size) * POSITION_VARIANCE_M2)
    return filt


def test_a_sensor_added_as_a_model_function_gets_the_kalman_update():
    filt = make_filter()
    innovation, variance, weight = filt.update(barometer_height, 1.7, BAROMETER_VARIANCE_M2, rejection_threshold=5.0)
    gain = POSITION_VARIANCE_M2 / (POSITION_VARIANCE_M2 + BAROMETER_VARIANCE_M2)
    assert (innovation, weight) == (pytest.approx(0.5), 1.0)
    assert variance == pytest.approx(POSITION_VARIANCE_M2 + BAROMETER_VARIANCE_M2)
    assert filt.position_m == pytest.approx([0.5, -0.2, 1.2 + gain * 0.5])
    assert filt.covariance[Z, Z] == pytest.approx(POSITION_VARIANCE_M2 * (1.0 - gain))
    assert filt.covariance[0, 0] == pytest.approx(POSITION_VARIANCE_M2)  # uncorrelated: untouched


def test_a_new_sensor_is_gated_like_the_tdoa():
    filt = make_filter()
    before = filt.covariance.copy()
    *_, weight = filt.update(barometer_height, 1.2 + 10.0, BAROMETER_VARIANCE_M2, rejection_threshold=4.0)
    assert weight == 0.0
    assert filt.position_m[2] == 1.2 and np.array_equal(filt.covariance, before)


def test_a_model_finds_the_jacobian_row_clean_after_another_models_update():
    """The TDOA model writes the bias entries too; the next model must not inherit them."""
    filt = make_filter(AnchorBiases(count=2, std_m=0.2, time_constant_s=2.0))
    filt.update_tdoa((-3.1, -4.0, 0.2), (4.0, 3.7, 3.1), 0.3, 0.01, rejection_threshold=1e9, bias_a=0, bias_b=1)
    biases_before = list(filt.anchor_bias_m)
    filt.covariance = np.eye(filt.size) * POSITION_VARIANCE_M2  # nothing correlates z with the biases
    filt.update(barometer_height, 1.7, BAROMETER_VARIANCE_M2, rejection_threshold=5.0)
    assert filt.anchor_bias_m == biases_before
