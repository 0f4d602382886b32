"""The forecast: the filter's state now carried over the IMU it has not taken, by their
integrated motion, equal to the filter's own propagation over them."""

import copy
import math

import numpy as np
import pytest

from uwb_common.core.imu import ImuNoise
from uwb_eskf.core.eskf import ErrorStateKalmanFilter
from uwb_eskf.core.forecast import DeadReckoning, Forecast
from uwb_eskf.core.measurements import ImuSample

IMU_MAX_GAP_S = 0.1


def moving_filter():
    """A filter tilted, moving and with biases, as in flight."""
    filt = ErrorStateKalmanFilter(ImuNoise(0.05, 0.005, 0.01, 0.0005), (0.0, 0.0, 0.09))
    filt.reset((0.5, -0.2, 1.2), (0.4, -0.3, 0.1), (0.96, 0.1, -0.2, 0.17), (0.05, -0.02, 0.1),
               (0.01, 0.003, -0.02), np.eye(15) * 0.01)
    return filt


def flight_samples(start_s, count, rate_hz=1000.0, seed=0):
    """A wobbling IMU: gravity and a few m/s² of motion, turning at up to 2 rad/s."""
    rng = np.random.default_rng(seed)
    samples = []
    for k in range(1, count + 1):
        t = k / rate_hz
        accel = (1.5 * math.sin(3 * t) + 0.2 * rng.normal(), -2.0 + 0.2 * rng.normal(), 9.81 + math.cos(5 * t))
        gyro = (2.0 * math.sin(2 * t), 0.5 * math.cos(t), -0.3 + 0.05 * rng.normal())
        samples.append(ImuSample(start_s + t, accel, gyro))
    return samples


def propagated(filt, start_s, samples):
    """A copy of the filter carried over `samples` by its own propagation."""
    filt = copy.deepcopy(filt)
    time_s = start_s
    for sample in samples:
        filt.predict(sample.accel_m_s2, sample.gyro_rad_s, sample.time_s - time_s)
        time_s = sample.time_s
    return filt


def assert_same_state(state, filt):
    assert np.allclose(state.position_m, filt.position_m, rtol=0, atol=1e-9)
    assert np.allclose(state.velocity_m_s, filt.velocity_m_s, rtol=0, atol=1e-9)
    assert np.allclose(state.quaternion, filt.quaternion, rtol=0, atol=1e-12)


def test_a_forecast_is_the_filters_own_propagation_over_the_same_samples():
    filt, samples = moving_filter(), flight_samples(10.0, 1000)
    forecast = Forecast(filt, 10.0, IMU_MAX_GAP_S)
    for sample in samples:
        assert forecast.advance(sample)
    assert_same_state(forecast.state_from(filt, 10.0), propagated(filt, 10.0, samples))


def test_a_forecast_carries_a_later_corrected_state_of_the_filter_without_propagating_again():
    """The filter takes 400 of the samples and is corrected: the forecast from its new state
    is that state propagated over the other 600 (the start's biases unchanged)."""
    filt, samples = moving_filter(), flight_samples(10.0, 1000)
    forecast = Forecast(filt, 10.0, IMU_MAX_GAP_S)
    for sample in samples:
        forecast.advance(sample)
    later = propagated(filt, 10.0, samples[:400])
    later.position_m = [later.position_m[0] + 0.3, later.position_m[1] - 0.1, later.position_m[2]]
    later.velocity_m_s = [later.velocity_m_s[0], later.velocity_m_s[1] + 0.2, later.velocity_m_s[2]]
    later.quaternion = tuple(np.divide((0.999, 0.02, -0.03, 0.01), np.linalg.norm((0.999, 0.02, -0.03, 0.01))))
    state = forecast.state_from(later, samples[399].time_s)
    assert_same_state(state, propagated(later, samples[399].time_s, samples[400:]))


def test_a_forecast_carries_the_filters_accelerometer_bias_now_exactly():
    filt, samples = moving_filter(), flight_samples(10.0, 1000)
    forecast = Forecast(filt, 10.0, IMU_MAX_GAP_S)
    for sample in samples:
        forecast.advance(sample)
    filt.accel_bias_m_s2 = [0.2, -0.15, 0.3]
    assert_same_state(forecast.state_from(filt, 10.0), propagated(filt, 10.0, samples))


def test_a_forecast_knows_no_state_at_a_stamp_it_has_not_carried():
    filt, samples = moving_filter(), flight_samples(10.0, 10)
    forecast = Forecast(filt, 10.0, IMU_MAX_GAP_S)
    for sample in samples:
        forecast.advance(sample)
    assert forecast.state_from(filt, samples[3].time_s + 1e-4) is None


def test_a_forecast_stops_following_at_a_gap_longer_than_the_imu_may_leave():
    filt = moving_filter()
    forecast = Forecast(filt, 10.0, IMU_MAX_GAP_S)
    assert forecast.advance(ImuSample(10.001, (0.0, 0.0, 9.81), (0.0, 0.0, 0.0)))
    assert not forecast.advance(ImuSample(10.5, (0.0, 0.0, 9.81), (0.0, 0.0, 0.0)))
    assert not forecast.following
    assert forecast.time_s == pytest.approx(10.001)


def test_a_forecast_skips_the_samples_the_estimator_would_skip():
    filt = moving_filter()
    forecast = Forecast(filt, 10.0, IMU_MAX_GAP_S)
    assert forecast.advance(ImuSample(10.001, (math.nan, 0.0, 9.81), (0.0, 0.0, 0.0)))
    assert forecast.advance(ImuSample(10.0, (0.0, 0.0, 9.81), (0.0, 0.0, 0.0)))
    assert forecast.time_s == 10.0


def test_dead_reckoning_carries_a_forecast_state_by_the_filters_own_steps_with_its_biases_now():
    filt, samples = moving_filter(), flight_samples(10.0, 200)
    forecast = Forecast(filt, 10.0, IMU_MAX_GAP_S)
    for sample in samples[:50]:
        forecast.advance(sample)
    dead_reckoning = DeadReckoning(forecast.state_from(filt, 10.0), forecast.time_s, IMU_MAX_GAP_S)
    later = propagated(filt, 10.0, samples[:50])
    filt.accel_bias_m_s2 = later.accel_bias_m_s2 = [0.1, 0.0, -0.2]
    filt.gyro_bias_rad_s = later.gyro_bias_rad_s = [0.0, 0.02, 0.01]
    for sample in samples[50:]:
        assert dead_reckoning.advance(sample, filt)
    assert_same_state(dead_reckoning, propagated(later, samples[49].time_s, samples[50:]))


def test_dead_reckoning_cannot_carry_a_state_over_a_time_jump():
    filt = moving_filter()
    forecast = Forecast(filt, 10.0, IMU_MAX_GAP_S)
    dead_reckoning = DeadReckoning(forecast.state_from(filt, 10.0), 10.0, IMU_MAX_GAP_S)
    assert not dead_reckoning.advance(ImuSample(10.5, (0.0, 0.0, 9.81), (0.0, 0.0, 0.0)), filt)
    assert dead_reckoning.time_s == 10.0
