"""The ESKF core: propagation, the TDOA Jacobian, the update, the gate convention."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from uwb_common.core.imu import GRAVITY_M_S2, ImuNoise
from uwb_eskf.core.eskf import (
    ErrorStateKalmanFilter,
    Rectification,
    quaternion_multiply,
    quaternion_to_matrix,
    rotation_vector_to_quaternion,
)

LEVER_ARM_M = (-0.01245, 0.00127, 0.0908)
ANCHOR_A = (-3.1, -4.0, 0.2)
ANCHOR_B = (4.0, 3.7, 3.1)


def attitude(roll_rad, pitch_rad, yaw_rad):
    """w-first body→world quaternion of ZYX Euler angles."""
    return tuple(Rotation.from_euler("ZYX", (yaw_rad, pitch_rad, roll_rad)).as_quat(scalar_first=True).tolist())


def make_filter(quaternion=(1.0, 0.0, 0.0, 0.0), variance=0.01):
    filt = ErrorStateKalmanFilter(ImuNoise(0.05, 0.005, 0.01, 0.0005), LEVER_ARM_M)
    filt.reset((0.5, -0.2, 1.2), (0.0, 0.0, 0.0), quaternion, (0, 0, 0), (0, 0, 0), np.eye(15) * variance)
    return filt


def predicted_tdoa(position, quaternion):
    rotation = np.array(quaternion_to_matrix(*quaternion)).reshape(3, 3)
    antenna = np.asarray(position) + rotation @ LEVER_ARM_M
    return np.linalg.norm(antenna - ANCHOR_B) - np.linalg.norm(antenna - ANCHOR_A)


def test_level_still_imu_keeps_the_state_still():
    filt = make_filter()
    for _ in range(1000):
        filt.predict((0.0, 0.0, GRAVITY_M_S2), (0.0, 0.0, 0.0), 0.001)
    assert np.allclose(filt.position_m, (0.5, -0.2, 1.2), atol=1e-9)
    assert np.allclose(filt.velocity_m_s, 0.0, atol=1e-9)


def test_constant_body_acceleration_integrates_to_half_a_t_squared():
    filt = make_filter()
    for _ in range(1000):
        filt.predict((1.0, 0.0, GRAVITY_M_S2), (0.0, 0.0, 0.0), 0.001)
    assert filt.velocity_m_s[0] == pytest.approx(1.0, abs=1e-9)
    assert filt.position_m[0] == pytest.approx(0.5 + 0.5, abs=1e-6)


def test_constant_rate_rotates_by_rate_times_time():
    filt = make_filter()
    for _ in range(1000):
        filt.predict((0.0, 0.0, GRAVITY_M_S2), (0.0, 0.0, 0.5), 0.001)
    w, _, _, z = filt.quaternion
    assert 2 * math.atan2(z, w) == pytest.approx(0.5, abs=1e-9)


def linearised_transition(rotation, accel, gyro, dt, size=15):
    """F over one IMU step as Solà §7.2 builds it, with the ½Δt² position terms."""
    def skew(v):
        return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])

    transition = np.eye(size)
    transition[0:3, 3:6] = np.eye(3) * dt
    transition[0:3, 6:9] = -rotation @ skew(accel) * dt * dt / 2
    transition[0:3, 9:12] = -rotation * dt * dt / 2
    transition[3:6, 6:9] = -rotation @ skew(accel) * dt
    transition[3:6, 9:12] = -rotation * dt
    transition[3:6, 12:15] = rotation @ skew(accel) * dt * dt / 2
    increment = np.array(quaternion_to_matrix(*rotation_vector_to_quaternion(*(gyro * dt)))).reshape(3, 3)
    transition[6:9, 6:9] = increment.T
    transition[6:9, 12:15] = -np.eye(3) * dt
    return transition


def propagated_once(filt, accel, gyro, dt):
    """The filter's covariance before one step from a random start, and its rotation then."""
    start = np.random.default_rng(1).normal(size=(filt.size, filt.size))
    filt.covariance = start @ start.T
    before = filt.covariance.copy()
    rotation = np.array(quaternion_to_matrix(*filt.quaternion)).reshape(3, 3)
    filt.predict(tuple(accel), tuple(gyro), dt)
    return before, rotation


ACCEL, GYRO, DT = np.array([0.3, -0.2, 9.7]), np.array([0.2, 0.1, -0.3]), 0.002
IMU_NOISE_PER_SECOND = np.repeat(np.square([0.0, 0.05, 0.005, 0.01, 0.0005]), 3)


def test_propagated_covariance_matches_the_linearised_transition():
    """One step against an explicitly built F and Q."""
    filt = make_filter(attitude(0.1, -0.2, 0.7))
    before, rotation = propagated_once(filt, ACCEL, GYRO, DT)
    transition = linearised_transition(rotation, ACCEL, GYRO, DT)
    assert np.allclose(filt.covariance, transition @ before @ transition.T + np.diag(IMU_NOISE_PER_SECOND * DT),
                       atol=1e-12)


def rectified_filter(rectification, vibration, accel_bias=(0.1, -0.05, 0.02)):
    filt = ErrorStateKalmanFilter(ImuNoise(0.05, 0.005, 0.01, 0.0005), LEVER_ARM_M,
                                  rectification=Rectification(std=1.0, random_walk=0.03))
    filt.reset((0.5, -0.2, 1.2), (0.0, 0.0, 0.0), attitude(0.1, -0.2, 0.7), accel_bias, (0, 0, 0), np.eye(18) * 0.01)
    filt.rectification = list(rectification)
    filt.set_vibration(vibration)
    return filt


def test_the_accelerometer_offset_is_the_bias_plus_the_rectification_times_the_vibration():
    rectification, vibration, bias = (-1.0, -0.5, 0.2), (2.0, 1.0, 0.5), (0.1, -0.05, 0.02)
    rectified = rectified_filter(rectification, vibration, bias)
    plain = make_filter(attitude(0.1, -0.2, 0.7))
    offset = [b + k * s for b, k, s in zip(bias, rectification, vibration, strict=True)]
    plain.reset(plain.position_m, plain.velocity_m_s, plain.quaternion, offset, (0, 0, 0), np.eye(15) * 0.01)
    for _ in range(100):
        rectified.predict(tuple(ACCEL), tuple(GYRO), 0.001)
        plain.predict(tuple(ACCEL), tuple(GYRO), 0.001)
    assert np.allclose(rectified.position_m, plain.position_m, atol=1e-12)
    assert np.allclose(rectified.velocity_m_s, plain.velocity_m_s, atol=1e-12)


def test_the_rectification_states_enter_the_covariance_as_the_bias_does_scaled_by_the_vibration():
    vibration = np.array([2.0, 1.0, 0.5])
    filt = rectified_filter((-1.0, -0.5, 0.0), tuple(vibration))
    before, rotation = propagated_once(filt, ACCEL, GYRO, DT)
    offset = np.array(filt.accel_bias_m_s2) + np.array(filt.rectification) * vibration
    transition = linearised_transition(rotation, ACCEL - offset, GYRO, DT, size=18)
    transition[0:3, 15:18] = -rotation * vibration * DT * DT / 2
    transition[3:6, 15:18] = -rotation * vibration * DT
    noise = np.concatenate([IMU_NOISE_PER_SECOND, np.full(3, 0.03 ** 2)]) * DT
    assert np.allclose(filt.covariance, transition @ before @ transition.T + np.diag(noise), atol=1e-12)


def numeric_tdoa_jacobian(position, quaternion, step=1e-6):
    """∂d/∂δp and ∂d/∂δθ (local) by central differences."""
    jacobian = []
    for axis in range(3):
        delta = np.zeros(3)
        delta[axis] = step
        jacobian.append((predicted_tdoa(position + delta, quaternion) - predicted_tdoa(position - delta, quaternion))
                        / (2 * step))
    for axis in range(3):
        delta = np.zeros(3)
        delta[axis] = step
        plus = quaternion_multiply(quaternion, rotation_vector_to_quaternion(*delta))
        minus = quaternion_multiply(quaternion, rotation_vector_to_quaternion(*-delta))
        jacobian.append((predicted_tdoa(position, plus) - predicted_tdoa(position, minus)) / (2 * step))
    return np.array(jacobian)


def filter_tdoa_jacobian(filt):
    """H (position and attitude parts) as the filter applies it: with P = I the injected
    correction is Hᵀ r / S."""
    position, quaternion = np.array(filt.position_m), filt.quaternion
    filt.covariance = np.eye(15)
    measured = predicted_tdoa(position, quaternion) + 1e-3
    innovation, variance, _ = filt.update_tdoa(ANCHOR_A, ANCHOR_B, measured, 1.0, rejection_threshold=1e9)
    scale = variance / innovation
    rotation = Rotation.from_quat(quaternion, scalar_first=True).inv() * Rotation.from_quat(filt.quaternion,
                                                                                            scalar_first=True)
    return np.concatenate([(np.array(filt.position_m) - position) * scale, rotation.as_rotvec() * scale])


@pytest.mark.parametrize("quaternion", [(1.0, 0.0, 0.0, 0.0), attitude(0.3, -0.4, 1.1)])
def test_tdoa_jacobian_matches_finite_differences_including_the_lever_arm(quaternion):
    filt = make_filter(quaternion)
    expected = numeric_tdoa_jacobian(np.array(filt.position_m), quaternion)
    assert np.allclose(filter_tdoa_jacobian(filt), expected, rtol=1e-6, atol=1e-7)


def test_lever_arm_makes_the_attitude_observable():
    filt = make_filter(attitude(0.3, -0.4, 1.1))
    assert np.linalg.norm(numeric_tdoa_jacobian(np.array(filt.position_m), filt.quaternion)[3:]) > 3e-3


def test_update_moves_the_prediction_towards_the_measurement():
    filt = make_filter()
    measured = predicted_tdoa(filt.position_m, filt.quaternion) + 0.3
    *_, accepted = filt.update_tdoa(ANCHOR_A, ANCHOR_B, measured, 0.01, rejection_threshold=5.0)
    after = predicted_tdoa(filt.position_m, filt.quaternion)
    assert accepted
    assert abs(measured - after) < 0.3 * 0.5


def test_update_keeps_the_covariance_symmetric_positive_definite():
    filt = make_filter()
    rng = np.random.default_rng(3)
    for _ in range(500):
        filt.predict((0.1, 0.0, GRAVITY_M_S2), (0.01, 0.02, 0.0), 0.001)
        measured = predicted_tdoa(filt.position_m, filt.quaternion) + rng.normal(0, 0.1)
        *_, accepted = filt.update_tdoa(ANCHOR_A, ANCHOR_B, measured, 0.01, rejection_threshold=5.0)
        assert accepted
    assert np.array_equal(filt.covariance, filt.covariance.T)
    assert np.linalg.eigvalsh(filt.covariance).min() > 0


@pytest.mark.parametrize(("sigmas", "accepted"), [(2.99, True), (3.01, False)])
def test_gate_compares_the_mahalanobis_distance_with_the_threshold(sigmas, accepted):
    filt = make_filter()
    probe_innovation, probe_variance, _ = filt.update_tdoa(ANCHOR_A, ANCHOR_B, 0.0, 0.01, rejection_threshold=0.0)
    predicted = 0.0 - probe_innovation
    measured = predicted + sigmas * math.sqrt(probe_variance)
    innovation, variance, was_accepted = filt.update_tdoa(ANCHOR_A, ANCHOR_B, measured, 0.01, rejection_threshold=3.0)
    assert (was_accepted > 0) is accepted
    assert abs(innovation) / math.sqrt(variance) == pytest.approx(sigmas)


def test_rejected_update_leaves_the_state_untouched():
    filt = make_filter()
    position, covariance = list(filt.position_m), filt.covariance.copy()
    *_, accepted = filt.update_tdoa(ANCHOR_A, ANCHOR_B, 50.0, 0.01, rejection_threshold=3.0)
    assert not accepted
    assert filt.position_m == position
    assert np.array_equal(filt.covariance, covariance)


def test_reset_refuses_a_non_finite_covariance():
    filt = make_filter()
    bad = np.eye(15)
    bad[2, 2] = np.nan
    with pytest.raises(ValueError, match="finite 15×15"):
        filt.reset((0, 0, 0), (0, 0, 0), (1, 0, 0, 0), (0, 0, 0), (0, 0, 0), bad)


def test_decimated_covariance_propagation_matches_per_sample_propagation():
    rng = np.random.default_rng(4)
    samples = [((0.5 * np.sin(0.01 * k), 0.3, GRAVITY_M_S2), (0.2, -0.1, 0.3 * np.cos(0.01 * k))) for k in range(1000)]
    every_sample, decimated = make_filter(), make_filter()
    decimated.covariance_period_s = 0.005
    start = rng.normal(size=(15, 15)) * 0.1
    every_sample.covariance = decimated.covariance = start @ start.T + np.eye(15) * 1e-3
    for accel, gyro in samples:
        every_sample.predict(accel, gyro, 0.001)
        decimated.predict(accel, gyro, 0.001)
    difference = np.abs(decimated.covariance - every_sample.covariance)
    assert difference.max() <= 0.005 * np.abs(every_sample.covariance).max()
    assert decimated.position_m == every_sample.position_m


def test_covariance_propagates_every_whole_period_of_imu_stamps_at_unix_time():
    """200 Hz stamps at 2026's Unix time, 10 ms period: every second sample, although the
    intervals' float64 rounding leaves some pairs a fraction of a µs short of 10 ms."""
    filt = make_filter()
    filt.covariance_period_s = 0.01
    stamps_s = 1797890639.1 + 0.005 * np.arange(401)
    intervals_s = np.diff(stamps_s)
    assert np.any(intervals_s[0::2] + intervals_s[1::2] < 0.01)  # the rounding this is about
    for k, dt_s in enumerate(intervals_s.tolist()):
        filt.predict((0.0, 0.0, GRAVITY_M_S2), (0.0, 0.0, 0.1), dt_s)
        if k % 2:
            assert np.array_equal(filt.propagated_covariance, filt.covariance), f"sample {k}"
