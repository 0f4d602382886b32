"""The IMU that a smooth motion implies: specific force and body rates, with noise and biases.

A motion is given as smooth functions of time (position, ZYX Euler angles); its derivatives
come from central differences (error ~1e-8 m/s²), so the IMU is exactly what the motion
implies. The IMU carries white noise and random-walk biases with the densities of the
filter's ImuNoise. Used by the flight simulator of the tests and by the emulated handheld.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from uwb_common.core.imu import GRAVITY_M_S2, ImuNoise

STEP_S = 1e-4  # central-difference step

TimeFunction = Callable[[np.ndarray], np.ndarray]  # stamps (n,) -> values (n, 3)


@dataclass(frozen=True)
class Motion:
    """A body's motion sampled at stamps (n,): world-frame kinematics, body→world attitudes."""

    time_s: np.ndarray
    position_m: np.ndarray  # (n, 3)
    velocity_m_s: np.ndarray  # (n, 3)
    acceleration_m_s2: np.ndarray  # (n, 3)
    attitude: Rotation  # n rotations, body→world
    body_rate_rad_s: np.ndarray  # (n, 3), in the body frame


@dataclass(frozen=True)
class SynthesisedImu:
    imu: np.ndarray  # (n, 7): stamp s, specific force m/s² (3), rate rad/s (3)
    accel_bias_m_s2: np.ndarray  # (n, 3), the truth
    gyro_bias_rad_s: np.ndarray  # (n, 3)


def attitudes(euler_rad: np.ndarray) -> Rotation:
    """Body→world rotations of ZYX Euler angles (rows roll, pitch, yaw)."""
    return Rotation.from_euler("ZYX", euler_rad[:, ::-1])


def sample_motion(time_s: np.ndarray, position_m: TimeFunction, euler_rad: TimeFunction) -> Motion:
    """The motion of smooth `position_m(t)` and `euler_rad(t)` at `time_s`."""
    h = STEP_S
    before, position, after = position_m(time_s - h), position_m(time_s), position_m(time_s + h)
    # ω in the body frame: the rotation from t − h to t + h over 2h.
    body_rate = (attitudes(euler_rad(time_s - h)).inv() * attitudes(euler_rad(time_s + h))).as_rotvec() / (2 * h)
    return Motion(time_s=time_s, position_m=position, velocity_m_s=(after - before) / (2 * h),
                  acceleration_m_s2=(after - 2 * position + before) / h ** 2, attitude=attitudes(euler_rad(time_s)),
                  body_rate_rad_s=body_rate)


def synthesise_imu(motion: Motion, imu_noise: ImuNoise, rng: np.random.Generator, accel_bias_m_s2=(0.0, 0.0, 0.0),
                   gyro_bias_rad_s=(0.0, 0.0, 0.0)) -> SynthesisedImu:
    """The IMU samples at the motion's stamps (evenly spaced), biases starting at the given values."""
    n = len(motion.time_s)
    dt_s = float(motion.time_s[1] - motion.time_s[0]) if n > 1 else 1.0
    accel_bias = _random_walk(n, dt_s, imu_noise.accel_bias_random_walk, np.asarray(accel_bias_m_s2, float), rng)
    gyro_bias = _random_walk(n, dt_s, imu_noise.gyro_bias_random_walk, np.asarray(gyro_bias_rad_s, float), rng)
    rotation = motion.attitude.as_matrix()
    specific_force = np.einsum("nji,nj->ni", rotation, motion.acceleration_m_s2 + np.array([0.0, 0.0, GRAVITY_M_S2]))
    accel = specific_force + accel_bias + rng.normal(0.0, imu_noise.accel_noise_density / np.sqrt(dt_s), (n, 3))
    gyro = (motion.body_rate_rad_s + gyro_bias
            + rng.normal(0.0, imu_noise.gyro_noise_density / np.sqrt(dt_s), (n, 3)))
    return SynthesisedImu(np.column_stack([motion.time_s, accel, gyro]), accel_bias, gyro_bias)


def _random_walk(n: int, dt_s: float, density: float, initial: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    steps = rng.normal(0.0, density * np.sqrt(dt_s), (n, 3))
    steps[0] = 0.0
    return initial + np.cumsum(steps, axis=0)
