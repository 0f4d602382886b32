"""16-state nominal / 15-state error ESKF for IMU + UWB TDOA (Solà 2017, §5–7), with optional
per-anchor NLOS bias states and vibration rectification states.

Nominal state: position p and velocity v in the world frame (z up, m, m/s), orientation q
(Hamilton, body→world, w-first), accelerometer bias b_a (m/s²), gyro bias b_ω (rad/s), one
range bias β_i (m) per anchor when `AnchorBiases` are given, and, with `rectification`, the
accelerometer's offset per m/s² of vibration k (per body axis, dimensionless).
Error state (15 + anchors + 3): δp, δv, δθ (local: q_true = q ⊗ Exp(δθ)), δb_a, δb_ω, δβ, δk.

Why rectification states: a MEMS accelerometer on a vibrating airframe reads an offset that
follows the vibration (vibration rectification). Against the truth, per 0.5 s block of the
UTIL flights, the offset in body x and y is a linear function of that block's vibration std
s: R² 0.8–0.95 on the 2021-04-25 Crazyflie (slope −0.9 to −1.4, offsets to −6 m/s² within
a second), slope −0.4 to −0.6 in x on the quieter 2021-04-26 one; nothing in z. The filter
reads the offset as b_a + k ⊙ s with s measured on every IMU block (`set_vibration`): the
offset then moves with the vibration at once, and its changes, which a tilt cannot make,
tell it apart from a tilt error. Explained by b_a alone, the gyro bias and attitude took it
up instead (15–20° of false roll and pitch on 0425-traj6) and b_a z the tilt's cosine.

Why anchor biases: on the UTIL flights each anchor's range is late by a bias that changes
with where the tag is (NLOS, antenna pattern): a TDOA then carries β_b − β_a. Fitted per
0.5 s window, seven per-anchor biases explain the TDOA residuals down from 0.30 to 0.17 m
RMS; treated as white noise they make the filter overconfident. A first-order Gauss–Markov
process per anchor (stationary std σ_β, time constant τ) models them; their sum is not
observable from differences and stays at its prior, which is harmless.

The cost of a small filter in Python is call overhead, not arithmetic: the nominal state is
kept in Python floats, only the covariance lives in numpy, F is preallocated and only its
changing entries are written, the process noise is added to the diagonal, and TDOA updates
are scalar with a 6-entry Jacobian. The ESKF reset Jacobian G is taken as identity (its
correction is second order in δθ, Solà §6.3).
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from uwb_common.core.imu import GRAVITY_M_S2, ImuNoise
from uwb_eskf.core.durations import STAMP_ROUNDING_S

STATE_SIZE = 15  # the IMU error states; anchor biases follow them


class ErrorState:
    """Where each IMU error state is in the error state (anchor biases and rectification
    coefficients follow from STATE_SIZE on)."""

    POSITION = slice(0, 3)  # δp, m
    VELOCITY = slice(3, 6)  # δv, m/s
    ATTITUDE = slice(6, 9)  # δθ, rad, local: q_true = q ⊗ Exp(δθ)
    ACCEL_BIAS = slice(9, 12)  # δb_a, m/s²
    GYRO_BIAS = slice(12, 15)  # δb_ω, rad/s
    POSITION_VELOCITY = slice(0, 6)  # δp and δv: what a re-initialisation resets
    POSE = (0, 1, 2, 6, 7, 8)  # δp and δθ: what a pose's covariance covers


# A scalar measurement model: writes ∂h/∂δx into the filter's Jacobian row (all zeros on entry)
# and returns the prediction h(x̂). A new sensor is one such function given to `update`.
MeasurementModel = Callable[["ErrorStateKalmanFilter", np.ndarray], float]


def noise_diagonal_per_second(imu_noise: ImuNoise) -> np.ndarray:
    """Q/Δt on the diagonal of the 15-state error covariance."""
    blocks = (0.0, imu_noise.accel_noise_density, imu_noise.gyro_noise_density,
              imu_noise.accel_bias_random_walk, imu_noise.gyro_bias_random_walk)
    return np.repeat(np.square(blocks), 3)


@dataclass(frozen=True)
class Rectification:
    """The prior std of the vibration rectification coefficients k (per axis, dimensionless:
    m/s² of offset per m/s² of vibration std) and their random walk (1/√s)."""

    std: float
    random_walk: float


@dataclass(frozen=True)
class AnchorBiases:
    """Gauss–Markov range biases, one per anchor: stationary std (m), time constant (s)."""

    count: int
    std_m: float
    time_constant_s: float


def quaternion_to_matrix(w: float, x: float, y: float, z: float) -> tuple[float, ...]:
    """Row-major 3×3 rotation matrix (9 floats) of a unit quaternion."""
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    return (1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy),
            2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx),
            2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy))


def lever_arm_in_world_m(quaternion: tuple[float, ...], lever_arm_m: tuple[float, float, float]) -> tuple[float, ...]:
    """R l: the IMU → antenna lever arm (body frame, m) rotated into the world frame."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = quaternion_to_matrix(*quaternion)
    lx, ly, lz = lever_arm_m
    return (r00 * lx + r01 * ly + r02 * lz, r10 * lx + r11 * ly + r12 * lz, r20 * lx + r21 * ly + r22 * lz)


def rotation_vector_to_quaternion(rx: float, ry: float, rz: float) -> tuple[float, float, float, float]:
    """Exp of a rotation vector (rad) as a unit quaternion (closed form, small-angle safe)."""
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    if angle < 1e-9:
        return (1.0, 0.5 * rx, 0.5 * ry, 0.5 * rz)
    scale = math.sin(0.5 * angle) / angle
    return (math.cos(0.5 * angle), rx * scale, ry * scale, rz * scale)


def quaternion_multiply(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, float, float, float]:
    """Hamilton product a ⊗ b, renormalised so that the nominal attitude stays a unit
    quaternion over hundreds of thousands of steps."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    w = aw * bw - ax * bx - ay * by - az * bz
    x = aw * bx + ax * bw + ay * bz - az * by
    y = aw * by - ax * bz + ay * bw + az * bx
    z = aw * bz + ax * by - ay * bx + az * bw
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    return (w / norm, x / norm, y / norm, z / norm)


def propagate_nominal(position_m: list[float], velocity_m_s: list[float], quaternion: tuple[float, ...],
                      accel_bias_m_s2, gyro_bias_rad_s, accel_m_s2, gyro_rad_s, dt_s: float,
                      gravity_m_s2: float = GRAVITY_M_S2) -> tuple:
    """The nominal state over one IMU sample: position and velocity (lists) updated in place;
    returns the new quaternion, the old one's rotation matrix (9), the bias-corrected specific
    force (3, body, m/s²) and rotation vector (3, rad) that the covariance step needs. The
    runner's forecast (`core/forecast.py`) integrates the same steps without gravity
    (`gravity_m_s2` 0) relative to a starting state, so that the two agree to rounding."""
    ax = accel_m_s2[0] - accel_bias_m_s2[0]
    ay = accel_m_s2[1] - accel_bias_m_s2[1]
    az = accel_m_s2[2] - accel_bias_m_s2[2]
    rotation = quaternion_to_matrix(*quaternion)
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation
    world_ax = r00 * ax + r01 * ay + r02 * az
    world_ay = r10 * ax + r11 * ay + r12 * az
    world_az = r20 * ax + r21 * ay + r22 * az - gravity_m_s2
    p, v = position_m, velocity_m_s
    half_dt2 = 0.5 * dt_s * dt_s
    p[0] += v[0] * dt_s + world_ax * half_dt2
    p[1] += v[1] * dt_s + world_ay * half_dt2
    p[2] += v[2] * dt_s + world_az * half_dt2
    v[0] += world_ax * dt_s
    v[1] += world_ay * dt_s
    v[2] += world_az * dt_s
    rx = (gyro_rad_s[0] - gyro_bias_rad_s[0]) * dt_s
    ry = (gyro_rad_s[1] - gyro_bias_rad_s[1]) * dt_s
    rz = (gyro_rad_s[2] - gyro_bias_rad_s[2]) * dt_s
    return (quaternion_multiply(quaternion, rotation_vector_to_quaternion(rx, ry, rz)), rotation,
            ax, ay, az, rx, ry, rz)


class ErrorStateKalmanFilter:
    """IMU propagation and scalar TDOA updates with an IMU→antenna lever arm (body frame, m).

    The nominal state follows every IMU sample. The covariance is propagated once every
    `covariance_period_s` (0: every sample) over the accumulated interval, with F from the
    interval's mean specific force and summed rotation: at 1 kHz IMU this saves most of the
    matrix work at a first-order-equivalent covariance (the reference system ran its whole
    ESKF at 420 Hz, PX4's EKF2 predicts its covariance from down-sampled IMU data likewise).
    TDOA updates use the covariance as last propagated, at most `covariance_period_s` old,
    and so do the outputs (`propagated_covariance`): reading it never changes the schedule, so
    the estimate does not depend on how often it is read. `covariance` brings it up to date.
    """

    def __init__(self, imu_noise: ImuNoise, lever_arm_m: tuple[float, float, float],
                 covariance_period_s: float = 0.0, anchor_biases: AnchorBiases | None = None,
                 rectification: Rectification | None = None) -> None:
        self.lever_arm_m = tuple(float(value) for value in lever_arm_m)
        self.covariance_period_s = covariance_period_s
        biases = anchor_biases or AnchorBiases(0, 1.0, 1.0)
        self._biases = biases
        # Index of the first rectification state (None: none).
        self.rectification_index = None if rectification is None else STATE_SIZE + biases.count
        self.size = size = STATE_SIZE + biases.count + (0 if rectification is None else 3)
        self._noise_per_second = np.concatenate([noise_diagonal_per_second(imu_noise), np.zeros(size - STATE_SIZE)])
        if rectification is not None:
            self._noise_per_second[self.rectification_index:] = rectification.random_walk ** 2
        self._diagonal = slice(None, None, size + 1)
        self.position_m = [0.0, 0.0, 0.0]
        self.velocity_m_s = [0.0, 0.0, 0.0]
        self.quaternion = (1.0, 0.0, 0.0, 0.0)
        self.accel_bias_m_s2 = [0.0, 0.0, 0.0]
        self.gyro_bias_rad_s = [0.0, 0.0, 0.0]
        self.anchor_bias_m = [0.0] * biases.count
        self.rectification = [0.0, 0.0, 0.0]  # k per body axis
        self.vibration_m_s2 = (0.0, 0.0, 0.0)  # s: the vibration std per sample, per body axis
        self._covariance = np.eye(size)
        self._transition = np.eye(size)
        self._transition_flat = self._transition.reshape(-1)
        self._scratch = np.empty((size, size))
        self._transition_entries = _changing_transition_entries(size, self.rectification_index)
        self._bias_diagonal = [(STATE_SIZE + k) * (size + 1) for k in range(biases.count)]
        self._jacobian = np.zeros(size)
        self._clear_pending()

    @property
    def covariance(self) -> np.ndarray:
        """The error covariance (size × size), propagated up to the last IMU sample."""
        self.bring_covariance_up_to_date()
        return self._covariance

    @property
    def propagated_covariance(self) -> np.ndarray:
        """The error covariance as last propagated (at most `covariance_period_s` behind the
        nominal state); the filter's own array, not a copy."""
        return self._covariance

    @covariance.setter
    def covariance(self, value: np.ndarray) -> None:
        self._clear_pending()
        self._covariance = np.array(value, dtype=float)

    def reset(self, position_m, velocity_m_s, quaternion, accel_bias_m_s2, gyro_bias_rad_s,
              covariance: np.ndarray) -> None:
        """Set the IMU part of the state and the whole error covariance (size × size); the
        anchor biases and rectification coefficients keep their values."""
        covariance = np.array(covariance, dtype=float)
        if covariance.shape != (self.size, self.size) or not np.all(np.isfinite(covariance)):
            raise ValueError(f"covariance must be a finite {self.size}×{self.size} matrix")
        self.position_m = [float(value) for value in position_m]
        self.velocity_m_s = [float(value) for value in velocity_m_s]
        w, x, y, z = (float(value) for value in quaternion)
        norm = math.sqrt(w * w + x * x + y * y + z * z)
        self.quaternion = (w / norm, x / norm, y / norm, z / norm)
        self.accel_bias_m_s2 = [float(value) for value in accel_bias_m_s2]
        self.gyro_bias_rad_s = [float(value) for value in gyro_bias_rad_s]
        self.covariance = 0.5 * (covariance + covariance.T)

    def predict(self, accel_m_s2: tuple[float, float, float], gyro_rad_s: tuple[float, float, float],
                dt_s: float) -> None:
        """Propagate over `dt_s` with one IMU sample (specific force m/s², rate rad/s, body)."""
        self.quaternion, rotation, ax, ay, az, rx, ry, rz = propagate_nominal(
            self.position_m, self.velocity_m_s, self.quaternion, self.accel_offset_m_s2, self.gyro_bias_rad_s,
            accel_m_s2, gyro_rad_s, dt_s)
        if self._pending_s == 0.0:
            self._pending_rotation_matrix = rotation
        self._pending_s += dt_s
        pending = self._pending_sums
        pending[0] += ax * dt_s
        pending[1] += ay * dt_s
        pending[2] += az * dt_s
        pending[3] += rx
        pending[4] += ry
        pending[5] += rz
        if self._pending_s >= self.covariance_period_s - STAMP_ROUNDING_S:
            self._propagate_covariance()

    def antenna_position_m(self) -> tuple[float, float, float]:
        """Where the UWB antenna is (world frame, m): p + R l. The TDOA model writes the same
        sum out with the lag and keeps R for its Jacobian."""
        arm = lever_arm_in_world_m(self.quaternion, self.lever_arm_m)
        p = self.position_m
        return (p[0] + arm[0], p[1] + arm[1], p[2] + arm[2])

    @property
    def accel_offset_m_s2(self) -> tuple[float, float, float] | list[float]:
        """What the accelerometer reads besides the specific force (m/s², body): b_a + k ⊙ s."""
        if self.rectification_index is None:
            return self.accel_bias_m_s2
        b, k, s = self.accel_bias_m_s2, self.rectification, self.vibration_m_s2
        return (b[0] + k[0] * s[0], b[1] + k[1] * s[1], b[2] + k[2] * s[2])

    def set_vibration(self, vibration_m_s2: tuple[float, float, float]) -> None:
        """From now on the accelerometer vibrates this much (std per sample, m/s², per body axis)."""
        self.vibration_m_s2 = tuple(float(value) for value in vibration_m_s2)

    def _clear_pending(self) -> None:
        self._pending_s = 0.0
        self._pending_sums = [0.0] * 6  # ∫(a_m − offset)dt (3), ∫(ω_m − b_ω)dt (3) over the interval
        self._pending_rotation_matrix = None

    def _propagate_covariance(self) -> None:
        """P ← F P Fᵀ + Q over the pending interval T. F is Solà's (§7.2) plus the ½T²
        terms (position: -½R[a]×T², -½RT²; velocity from gyro bias: ½R[a]×T²) that one step
        over T needs to match the product of the per-sample steps it replaces."""
        dt_s = self._pending_s
        ax, ay, az, rx, ry, rz = self._pending_sums
        ax, ay, az = ax / dt_s, ay / dt_s, az / dt_s
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = self._pending_rotation_matrix
        e00, e01, e02, e10, e11, e12, e20, e21, e22 = quaternion_to_matrix(*rotation_vector_to_quaternion(rx, ry, rz))
        # -R[a]× and -R, the velocity's sensitivity to attitude and accelerometer bias.
        skew = ((r02 * ay - r01 * az), (r00 * az - r02 * ax), (r01 * ax - r00 * ay),
                (r12 * ay - r11 * az), (r10 * az - r12 * ax), (r11 * ax - r10 * ay),
                (r22 * ay - r21 * az), (r20 * az - r22 * ax), (r21 * ax - r20 * ay))
        rotation = (-r00, -r01, -r02, -r10, -r11, -r12, -r20, -r21, -r22)
        half_dt2 = 0.5 * dt_s * dt_s
        entries = (
            dt_s, dt_s, dt_s,
            *[value * half_dt2 for value in skew], *[value * half_dt2 for value in rotation],
            *[value * dt_s for value in skew], *[value * dt_s for value in rotation],
            *[-value * half_dt2 for value in skew],
            e00, e10, e20, e01, e11, e21, e02, e12, e22,
            -dt_s, -dt_s, -dt_s,
        )
        if self.rectification_index is not None:
            # δk acts as δb_a scaled per axis by the vibration: its columns are -R diag(s).
            sx, sy, sz = self.vibration_m_s2
            scaled = (rotation[0] * sx, rotation[1] * sy, rotation[2] * sz, rotation[3] * sx, rotation[4] * sy,
                      rotation[5] * sz, rotation[6] * sx, rotation[7] * sy, rotation[8] * sz)
            entries += (*[value * half_dt2 for value in scaled], *[value * dt_s for value in scaled])
        self._transition_flat[self._transition_entries] = entries
        biases = self._biases
        if biases.count:
            # Gauss–Markov: β ← φβ with φ = exp(−T/τ), variance σ²(1 − φ²) added per interval.
            decay = math.exp(-dt_s / biases.time_constant_s)
            self.anchor_bias_m = [value * decay for value in self.anchor_bias_m]
            self._transition_flat[self._bias_diagonal] = decay
            self._noise_per_second[STATE_SIZE:STATE_SIZE + biases.count] = (
                biases.std_m ** 2 * (1.0 - decay * decay) / dt_s)
        covariance = self._covariance
        np.matmul(self._transition, covariance, out=self._scratch)
        np.matmul(self._scratch, self._transition.T, out=covariance)
        covariance.reshape(-1)[self._diagonal] += self._noise_per_second * dt_s
        covariance += covariance.T  # F P Fᵀ in floating point is only nearly symmetric
        covariance *= 0.5
        self._clear_pending()

    def update(self, model: MeasurementModel, measured: float, variance: float, *,
               rejection_threshold: float = math.inf,
               full_weight_threshold: float = math.inf) -> tuple[float, float, float]:
        """Scalar update with a measurement `model` (see MeasurementModel), robustly weighted
        (`robust_weight`) against the covariance as last propagated. Returns (innovation r, its
        prior variance S, weight: 1 full, 0 rejected).

        A weighted update uses S/weight in place of S: an ordinary Kalman update with the
        measurement variance raised to S/weight − HPHᵀ, so the covariance stays honest, and the
        pull of a residual falls as 1/|r| beyond the threshold whatever P and R are
        (Cauchy-like; Zhao et al., RA-L 2021, use Geman–McClure weights for the same end)."""
        jacobian = self._jacobian
        innovation = measured - model(self, jacobian)
        covariance = self._covariance
        p_ht = covariance @ jacobian
        innovation_variance = float(jacobian @ p_ht) + variance
        weight = robust_weight(innovation * innovation / innovation_variance, full_weight_threshold,
                               rejection_threshold)
        if weight > 0.0:
            scale = weight / innovation_variance  # 1 / (S / weight)
            # P − P Hᵀ H P · scale: the outer product of one vector is exactly symmetric.
            downdate = np.multiply(p_ht[:, None], p_ht[None, :], out=self._scratch)
            downdate *= scale
            covariance -= downdate
            self._inject((p_ht * (innovation * scale)).tolist())
        jacobian[:] = 0.0
        return innovation, innovation_variance, weight

    def update_tdoa(self, anchor_a_m, anchor_b_m, distance_diff_m: float, variance_m2: float, *,
                    rejection_threshold: float, full_weight_threshold: float = math.inf, lag_s: float = 0.0,
                    bias_a: int | None = None, bias_b: int | None = None) -> tuple[float, float, float]:
        """`update` with the TDOA model (`tdoa_model`) of a distance difference (m)."""
        return self.update(tdoa_model(anchor_a_m, anchor_b_m, lag_s, bias_a, bias_b), distance_diff_m, variance_m2,
                           rejection_threshold=rejection_threshold, full_weight_threshold=full_weight_threshold)

    def update_zero_velocity(self, variance_m2_s2: float) -> None:
        """Three scalar updates of v = 0 (a pseudo-measurement while at rest), ungated."""
        self.bring_covariance_up_to_date()
        for axis in range(3):
            self.update(state_model(ErrorState.VELOCITY.start + axis, self.velocity_m_s[axis]), 0.0, variance_m2_s2)

    def update_zero_rate(self, mean_rate_rad_s, variance_rad2_s2: float) -> None:
        """Three scalar updates of the gyro bias from the mean rate of an at-rest block (the
        true rate is zero there, so the gyro reads its bias)."""
        self.bring_covariance_up_to_date()
        for axis in range(3):
            index = ErrorState.GYRO_BIAS.start + axis
            self.update(state_model(index, self.gyro_bias_rad_s[axis]), mean_rate_rad_s[axis], variance_rad2_s2)

    def bring_covariance_up_to_date(self) -> None:
        """Propagate the covariance over the IMU samples it has not been propagated over yet."""
        if self._pending_s > 0.0:
            self._propagate_covariance()

    def widen(self, states: slice, min_variance) -> None:
        """Raise the variances of `states` to at least `min_variance` (one value, or one per
        state) and drop their correlations: after a lock-out those correlations are wrong, and
        updates through them would corrupt the attitude and biases along with the position."""
        covariance = self.covariance
        variances = np.maximum(np.diag(covariance)[states], min_variance)
        covariance[states, :] = 0.0
        covariance[:, states] = 0.0
        block = covariance[states, states]
        block[np.diag_indices_from(block)] = variances

    def _inject(self, dx: list[float]) -> None:
        for axis in range(3):
            self.position_m[axis] += dx[axis]
            self.velocity_m_s[axis] += dx[3 + axis]
            self.accel_bias_m_s2[axis] += dx[9 + axis]
            self.gyro_bias_rad_s[axis] += dx[12 + axis]
        self.quaternion = quaternion_multiply(self.quaternion, rotation_vector_to_quaternion(*dx[ErrorState.ATTITUDE]))
        count = self._biases.count
        if count:
            self.anchor_bias_m = list(map(operator.add, self.anchor_bias_m, dx[STATE_SIZE:STATE_SIZE + count]))
        index = self.rectification_index
        if index is not None:
            self.rectification = list(map(operator.add, self.rectification, dx[index:index + 3]))


def robust_weight(squared_distance: float, full_weight_threshold: float, rejection_threshold: float) -> float:
    """Weight of an update by its squared Mahalanobis distance e² = r²/S: full up to
    `full_weight_threshold`, then (threshold/e)², 0 (rejected) beyond `rejection_threshold`
    (r²/S > threshold², the robot_localization `*_rejection_threshold` meaning)."""
    if squared_distance > rejection_threshold * rejection_threshold:
        return 0.0
    if squared_distance > full_weight_threshold * full_weight_threshold:
        return full_weight_threshold * full_weight_threshold / squared_distance
    return 1.0


def tdoa_model(anchor_a_m, anchor_b_m, lag_s: float = 0.0, bias_a: int | None = None,
               bias_b: int | None = None) -> MeasurementModel:
    """d = ‖t − a_b‖ − ‖t − a_a‖ + β_b − β_a (a_a the reference anchor; `bias_a`/`bias_b` index
    the anchors' bias states, None: none), measured `lag_s` before the nominal state's time
    (negative: after it).

    The antenna is moved back along the velocity by the lag (t = p + R l − v·lag), so a TDOA
    that reaches a live node a few ms after the IMU sample of its stamp is fused where the tag
    was when it was measured, as a replay in stamp order fuses it."""
    def predict(filt: ErrorStateKalmanFilter, jacobian: np.ndarray) -> float:
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = quaternion_to_matrix(*filt.quaternion)
        lx, ly, lz = filt.lever_arm_m
        p, v = filt.position_m, filt.velocity_m_s
        tx = p[0] + r00 * lx + r01 * ly + r02 * lz - v[0] * lag_s
        ty = p[1] + r10 * lx + r11 * ly + r12 * lz - v[1] * lag_s
        tz = p[2] + r20 * lx + r21 * ly + r22 * lz - v[2] * lag_s
        ax, ay, az = tx - anchor_a_m[0], ty - anchor_a_m[1], tz - anchor_a_m[2]
        bx, by, bz = tx - anchor_b_m[0], ty - anchor_b_m[1], tz - anchor_b_m[2]
        range_a = math.sqrt(ax * ax + ay * ay + az * az)
        range_b = math.sqrt(bx * bx + by * by + bz * bz)
        predicted = range_b - range_a
        if bias_a is not None:
            predicted += filt.anchor_bias_m[bias_b] - filt.anchor_bias_m[bias_a]
            jacobian[STATE_SIZE + bias_a], jacobian[STATE_SIZE + bias_b] = -1.0, 1.0
        gx, gy, gz = bx / range_b - ax / range_a, by / range_b - ay / range_a, bz / range_b - az / range_a
        # ∂d/∂δθ = -(Rᵀg)ᵀ[l]× = (l × Rᵀg)ᵀ
        wx = r00 * gx + r10 * gy + r20 * gz
        wy = r01 * gx + r11 * gy + r21 * gz
        wz = r02 * gx + r12 * gy + r22 * gz
        jacobian[0], jacobian[1], jacobian[2] = gx, gy, gz
        jacobian[3], jacobian[4], jacobian[5] = -lag_s * gx, -lag_s * gy, -lag_s * gz
        jacobian[6], jacobian[7], jacobian[8] = ly * wz - lz * wy, lz * wx - lx * wz, lx * wy - ly * wx
        return predicted

    return predict


def state_model(index: int, value: float) -> MeasurementModel:
    """A direct measurement of error state `index`, whose nominal value is `value`: H a unit vector."""
    def predict(filt: ErrorStateKalmanFilter, jacobian: np.ndarray) -> float:
        jacobian[index] = 1.0
        return value

    return predict


def _changing_transition_entries(size: int, rectification_index: int | None) -> np.ndarray:
    """Flat indices into F (size × size) written by `_propagate_covariance` for the IMU error
    states and the rectification coefficients, in the order it writes them (the bias decay is
    written separately)."""
    def block(row: int, col: int) -> list[int]:
        return [(row + i) * size + col + j for i in range(3) for j in range(3)]

    identity_dt = [i * size + 3 + i for i in range(3)]
    gyro_bias = [(6 + i) * size + 12 + i for i in range(3)]
    rectification = ([] if rectification_index is None
                     else block(0, rectification_index) + block(3, rectification_index))
    return np.array(identity_dt + block(0, 6) + block(0, 9) + block(3, 6) + block(3, 9) + block(3, 12)
                    + block(6, 6) + gyro_bias + rectification)
