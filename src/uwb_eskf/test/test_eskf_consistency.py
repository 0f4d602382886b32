"""Monte-Carlo consistency with Gaussian noise: NEES and NIS inside their 95% χ² bands,
and the RMSE within 25% of the posterior bound the filter reports.

Each run starts from the truth perturbed by a draw from the initial covariance, with
random-walk biases drawn from their priors, so that the filter's model is the truth's.
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from uwb_common.simulation.flight import FlightPlan, SimulatedFlight, TdoaSpec, simulate_flight
from uwb_eskf.core.config import EskfConfig
from uwb_eskf.core.eskf import STATE_SIZE, ErrorStateKalmanFilter, quaternion_multiply, rotation_vector_to_quaternion

RUNS = 30
PLAN = FlightPlan(duration_s=12.0, hold_s=0.5, ramp_s=1.5)
TDOA = TdoaSpec(rate_hz=50.0, std_m=0.1)
INITIAL_STD = np.array([0.1] * 3 + [0.1] * 3 + [0.02, 0.02, 0.1] + [0.05] * 3 + [0.005] * 3)
CHECK_EVERY = 200  # IMU samples (1 s)


def state_error(flight: SimulatedFlight, index: int, filt) -> np.ndarray:
    """15-dof error truth ⊖ estimate at truth sample `index` (δθ local: q_true = q ⊗ Exp(δθ))."""
    estimate = Rotation.from_quat(filt.quaternion, scalar_first=True)
    truth = Rotation.from_quat(flight.truth_quaternion[index], scalar_first=True)
    attitude_error = (estimate.inv() * truth).as_rotvec()
    return np.concatenate([
        flight.truth_position_m[index] - filt.position_m,
        flight.truth_velocity_m_s[index] - filt.velocity_m_s,
        attitude_error,
        flight.truth_accel_bias_m_s2[index] - filt.accel_bias_m_s2,
        flight.truth_gyro_bias_rad_s[index] - filt.gyro_bias_rad_s,
    ])


def monte_carlo(config: EskfConfig, anchors: dict):
    covariance0 = np.diag(INITIAL_STD ** 2)
    nees, nis, squared_error_m2, trace_m2 = [], [], [], []
    for run in range(RUNS):
        rng = np.random.default_rng(1000 + run)
        accel_bias, gyro_bias = rng.normal(0, INITIAL_STD[9:12]), rng.normal(0, INITIAL_STD[12:15])
        flight = simulate_flight(anchors, PLAN, TDOA, config.imu_noise(), config.lever_arm_m, rng,
                                 accel_bias_m_s2=accel_bias, gyro_bias_rad_s=gyro_bias)
        error0 = INITIAL_STD * rng.normal(size=STATE_SIZE)
        filt = ErrorStateKalmanFilter(config.imu_noise(), config.lever_arm_m)
        quaternion = quaternion_multiply(tuple(flight.truth_quaternion[0]),
                                         rotation_vector_to_quaternion(*-error0[6:9]))
        filt.reset(flight.truth_position_m[0] - error0[:3], flight.truth_velocity_m_s[0] - error0[3:6], quaternion,
                   accel_bias - error0[9:12], gyro_bias - error0[12:15], covariance0)
        imu, tdoa = flight.imu.tolist(), flight.tdoa.tolist()
        next_tdoa = 0
        for k in range(1, len(imu)):
            t = imu[k][0]
            filt.predict(imu[k][1:4], imu[k][4:7], t - imu[k - 1][0])
            while next_tdoa < len(tdoa) and tdoa[next_tdoa][0] <= t:
                _, a, b, diff, _ = tdoa[next_tdoa]
                innovation, variance, _ = filt.update_tdoa(anchors[int(a)], anchors[int(b)], diff, TDOA.std_m ** 2,
                                                           rejection_threshold=1e9)
                nis.append(innovation * innovation / variance)
                next_tdoa += 1
            if k % CHECK_EVERY == 0:
                error = state_error(flight, k, filt)
                nees.append(error @ np.linalg.solve(filt.covariance, error))
                squared_error_m2.append(error[:3] @ error[:3])
                trace_m2.append(np.trace(filt.covariance[:3, :3]))
    return np.array(nees).reshape(RUNS, -1), np.array(nis), np.array(squared_error_m2), np.array(trace_m2)


@pytest.fixture(scope="module")
def results(anchor_positions):
    return monte_carlo(EskfConfig(), anchor_positions)


def test_average_nees_is_inside_its_95_percent_band(results):
    nees = results[0]
    low, high = chi2.ppf([0.025, 0.975], RUNS * STATE_SIZE) / RUNS
    # The run-average at each check time is χ²(N·n)/N; averaging over check times narrows
    # its spread further, so this band is conservative.
    assert low <= nees.mean(axis=0).mean() <= high, nees.mean(axis=0)


def test_average_nis_is_inside_its_95_percent_band(results):
    nis = results[1]
    low, high = chi2.ppf([0.025, 0.975], len(nis)) / len(nis)
    assert low <= nis.mean() <= high


def test_position_rmse_is_within_25_percent_of_the_reported_bound(results):
    _, _, squared_error_m2, trace_m2 = results
    rmse, bound = np.sqrt(squared_error_m2.mean()), np.sqrt(trace_m2.mean())
    assert abs(rmse / bound - 1.0) <= 0.25, (rmse, bound)
