"""Flight simulator for tests: a smooth trajectory, IMU synthesis, TDOA with outliers.

The vehicle rests on the ground for `hold_s`, then eases (C² quintic) into a figure-eight
with small roll/pitch oscillations and a slow yaw swing; `imu_synthesis` turns that motion
into the IMU (white noise, random-walk biases). TDOA carries Gaussian noise and, when asked, NLOS biases, gross outliers
and the metre-level errors that real data shows while on the ground.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uwb_common.core.imu import ImuNoise
from uwb_common.simulation.imu_synthesis import sample_motion, synthesise_imu


@dataclass(frozen=True)
class FlightPlan:
    duration_s: float = 20.0
    hold_s: float = 2.0  # on the ground before take-off
    ramp_s: float = 2.0  # easing into the pattern
    start_m: tuple[float, float, float] = (0.0, 0.0, 0.05)
    pattern_size_m: tuple[float, float, float] = (1.5, 1.0, 0.8)  # figure-eight x/y amplitude, climb
    period_s: float = 10.0
    tilt_amplitude_rad: float = 0.1
    yaw_amplitude_rad: float = 0.3
    initial_yaw_rad: float = 0.0


@dataclass(frozen=True)
class TdoaSpec:
    rate_hz: float = 100.0
    std_m: float = 0.1
    pairs: tuple[tuple[int, int], ...] | None = None  # None: every ordered pair of anchors
    nlos_probability: float = 0.0
    nlos_bias_m: tuple[float, float] = (0.2, 0.6)  # uniform positive bias range
    outlier_probability: float = 0.0
    outlier_magnitude_m: tuple[float, float] = (1.0, 5.0)
    ground_error_std_m: float = 0.0  # extra error while the vehicle is below ground_height_m
    ground_height_m: float = 0.3
    # Per-anchor range biases, a Gauss–Markov process each (what the UTIL data show): a TDOA
    # carries β_b − β_a at its stamp.
    anchor_bias_std_m: float = 0.0
    anchor_bias_time_constant_s: float = 2.0


@dataclass(frozen=True)
class SimulatedFlight:
    imu: np.ndarray  # (n, 7): stamp s, specific force m/s² (3), rate rad/s (3)
    tdoa: np.ndarray  # (m, 5): stamp s, anchor a, anchor b, distance_diff m, variance 0
    truth_time_s: np.ndarray  # (n,) = imu stamps
    truth_position_m: np.ndarray  # (n, 3)
    truth_velocity_m_s: np.ndarray  # (n, 3)
    truth_quaternion: np.ndarray  # (n, 4) w-first, body→world
    truth_accel_bias_m_s2: np.ndarray  # (n, 3)
    truth_gyro_bias_rad_s: np.ndarray  # (n, 3)
    truth_anchor_bias_m: np.ndarray  # (n, anchors) in the order of the anchors mapping (zeros without biases)


def _ease(t: np.ndarray, plan: FlightPlan) -> np.ndarray:
    x = np.clip((t - plan.hold_s) / plan.ramp_s, 0.0, 1.0)
    return x * x * x * (10 - 15 * x + 6 * x * x)


def _position(t: np.ndarray, plan: FlightPlan) -> np.ndarray:
    ease = _ease(t, plan)
    phase = 2 * np.pi * np.maximum(t - plan.hold_s, 0.0) / plan.period_s
    sx, sy, sz = plan.pattern_size_m
    offset = np.column_stack([sx * np.sin(phase), sy * np.sin(2 * phase), sz + 0.2 * sz * np.sin(phase)])
    return np.asarray(plan.start_m) + ease[:, None] * offset


def _euler(t: np.ndarray, plan: FlightPlan) -> np.ndarray:
    ease = _ease(t, plan)
    phase = 2 * np.pi * np.maximum(t - plan.hold_s, 0.0) / plan.period_s
    roll = plan.tilt_amplitude_rad * np.sin(3 * phase)
    pitch = plan.tilt_amplitude_rad * np.cos(2 * phase)
    yaw = plan.yaw_amplitude_rad * np.sin(phase)
    return np.column_stack([ease * roll, ease * pitch, plan.initial_yaw_rad + ease * yaw])


def simulate_flight(anchors_m: dict[int, np.ndarray], plan: FlightPlan, tdoa: TdoaSpec, imu_noise: ImuNoise,
                    lever_arm_m, rng: np.random.Generator, imu_rate_hz: float = 200.0,
                    accel_bias_m_s2=(0.0, 0.0, 0.0), gyro_bias_rad_s=(0.0, 0.0, 0.0)) -> SimulatedFlight:
    dt_s = 1.0 / imu_rate_hz
    t = np.arange(1, int(plan.duration_s * imu_rate_hz) + 1) * dt_s
    motion = sample_motion(t, lambda time_s: _position(time_s, plan), lambda time_s: _euler(time_s, plan))
    imu = synthesise_imu(motion, imu_noise, rng, accel_bias_m_s2, gyro_bias_rad_s)
    antenna = motion.position_m + motion.attitude.apply(np.asarray(lever_arm_m, float))
    anchor_bias = _gauss_markov(len(t), len(anchors_m), dt_s, tdoa.anchor_bias_std_m,
                                tdoa.anchor_bias_time_constant_s, rng)
    return SimulatedFlight(
        imu=imu.imu,
        tdoa=_simulate_tdoa(t, antenna, anchors_m, anchor_bias, tdoa, rng),
        truth_time_s=t, truth_position_m=motion.position_m, truth_velocity_m_s=motion.velocity_m_s,
        truth_quaternion=motion.attitude.as_quat(canonical=True, scalar_first=True),
        truth_accel_bias_m_s2=imu.accel_bias_m_s2, truth_gyro_bias_rad_s=imu.gyro_bias_rad_s,
        truth_anchor_bias_m=anchor_bias,
    )


def _gauss_markov(n: int, count: int, dt_s: float, std: float, time_constant_s: float,
                  rng: np.random.Generator) -> np.ndarray:
    """(n, count) first-order Gauss–Markov processes started in their stationary distribution
    (zeros, drawing nothing from `rng`, when `std` is 0: other simulations stay as they were)."""
    if std == 0.0:
        return np.zeros((n, count))
    decay = np.exp(-dt_s / time_constant_s)
    values = np.empty((n, count))
    values[0] = rng.normal(0.0, std, count)
    shocks = rng.normal(0.0, std * np.sqrt(1.0 - decay * decay), (n, count))
    for k in range(1, n):
        values[k] = decay * values[k - 1] + shocks[k]
    return values


def _simulate_tdoa(imu_time_s: np.ndarray, antenna_m: np.ndarray, anchors_m: dict[int, np.ndarray],
                   anchor_bias_m: np.ndarray, spec: TdoaSpec, rng: np.random.Generator) -> np.ndarray:
    pairs = spec.pairs or tuple((a, b) for a in anchors_m for b in anchors_m if a != b)
    stamps = np.arange(imu_time_s[0], imu_time_s[-1], 1.0 / spec.rate_hz)
    # Stamped between IMU samples, as real data is; the antenna position is interpolated.
    stamps = stamps + rng.uniform(0.0, 0.5 / spec.rate_hz, len(stamps))
    stamps = stamps[stamps <= imu_time_s[-1]]
    where = np.column_stack([np.interp(stamps, imu_time_s, antenna_m[:, k]) for k in range(3)])
    chosen = np.array(pairs)[rng.integers(0, len(pairs), len(stamps))]
    position_a = np.array([anchors_m[a] for a in chosen[:, 0]])
    position_b = np.array([anchors_m[b] for b in chosen[:, 1]])
    diff = np.linalg.norm(where - position_b, axis=1) - np.linalg.norm(where - position_a, axis=1)
    column = {anchor: k for k, anchor in enumerate(anchors_m)}
    at = np.clip(np.searchsorted(imu_time_s, stamps), 0, len(imu_time_s) - 1)
    bias_a = anchor_bias_m[at, [column[a] for a in chosen[:, 0]]]
    diff += anchor_bias_m[at, [column[b] for b in chosen[:, 1]]] - bias_a
    diff += rng.normal(0.0, spec.std_m, len(stamps))
    nlos = rng.random(len(stamps)) < spec.nlos_probability
    diff[nlos] += rng.uniform(*spec.nlos_bias_m, nlos.sum())
    outlier = rng.random(len(stamps)) < spec.outlier_probability
    diff[outlier] += rng.choice([-1.0, 1.0], outlier.sum()) * rng.uniform(*spec.outlier_magnitude_m, outlier.sum())
    if spec.ground_error_std_m > 0:
        grounded = where[:, 2] < spec.ground_height_m
        diff[grounded] += rng.normal(0.0, spec.ground_error_std_m, grounded.sum())
    return np.column_stack([stamps, chosen, diff, np.zeros(len(stamps))])

