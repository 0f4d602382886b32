"""The estimator around the ESKF: input checks, self-initialisation, lock-out recovery.

Feed IMU samples and TDOA measurements in stamp order (`process_imu`, `process_tdoa`). The
estimator goes through three phases:

- LEVELLING: waits for the IMU to be still for `still_window_s` to get roll/pitch from
  gravity and the gyro bias from the mean rate;
- POSITIONING: tracks attitude with the gyro and tries a robust multilateration fix over
  the last `fix_window_s` of TDOA every `fix_interval_s`; it starts the filter only from a
  fix that explains most measurements (ground-phase data, off by metres, does not);
- TRACKING: IMU propagation and gated scalar TDOA updates, plus a zero-velocity update
  after every `still_window_s` block in which the IMU is at rest (motors off: far stricter
  limits than levelling uses, met by no block of a flying Crazyflie) while the estimated
  speed is below `rest_max_speed_m_s`. Blocks of `lockout_window` updates are judged; too
  many rejections or a median NIS far above χ²(1)'s means a lock-out or an inconsistent
  state. Then the position is re-initialised from a fix when one passes; when no position
  explains the recent TDOA the data are blamed: the state is kept and fusion suspended
  until a fix passes again (which re-initialises the position); with too few TDOA to tell,
  the position/velocity covariance is widened. Every recovery is recorded with its cause.

Bad input never raises: non-finite values, unknown anchors, duplicated, backwards or stale
stamps, repeated TDOA messages and IMU gaps are counted in `counters` and skipped (or, for
a time jump, make the position be initialised again).
"""

from __future__ import annotations

import enum
import math
from collections import Counter, deque
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy.spatial.transform import Rotation

from uwb_common.core.anchors import AnchorConstellation
from uwb_eskf.core.config import EskfConfig
from uwb_eskf.core.eskf import (
    GRAVITY_M_S2,
    ErrorStateKalmanFilter,
    quaternion_multiply,
    quaternion_to_matrix,
    rotation_vector_to_quaternion,
)
from uwb_eskf.core.multilateration import PositionFix, multilaterate

_RECENT_TDOA_CAPACITY = 2048


class Phase(enum.Enum):
    LEVELLING = "levelling"
    POSITIONING = "positioning"
    TRACKING = "tracking"


@dataclass(frozen=True)
class RecoveryEvent:
    time_s: float
    cause: str
    action: str


class Innovation(NamedTuple):
    """One TDOA update: kept for auditing (all of them, accepted or not)."""

    time_s: float
    anchor_a: int
    anchor_b: int
    innovation_m: float
    innovation_variance_m2: float
    accepted: bool


@dataclass
class Counters:
    imu: int = 0
    imu_non_finite: int = 0
    imu_duplicate_stamp: int = 0
    imu_backwards_stamp: int = 0
    imu_gaps: int = 0
    imu_time_jumps: int = 0
    zero_velocity_updates: int = 0
    tdoa: int = 0
    tdoa_non_finite: int = 0
    tdoa_same_anchor: int = 0
    tdoa_duplicate: int = 0
    tdoa_stale: int = 0
    tdoa_before_tracking: int = 0
    tdoa_while_suspended: int = 0
    tdoa_accepted: int = 0
    tdoa_rejected: int = 0
    tdoa_unknown_anchor: Counter = field(default_factory=Counter)  # by anchor id
    pair_accepted: Counter = field(default_factory=Counter)  # by (a, b)
    pair_rejected: Counter = field(default_factory=Counter)


def stamp_order(imu_stamps_s: np.ndarray, tdoa_stamps_s: np.ndarray) -> list[int]:
    """The order to feed a recording in: k < len(imu) is IMU row k, otherwise TDOA row
    k − len(imu). At equal stamps the IMU sample comes first (stable sort), so it propagates
    before the update."""
    return np.argsort(np.concatenate([imu_stamps_s, tdoa_stamps_s]), kind="stable").tolist()


class UwbImuEstimator:
    def __init__(self, config: EskfConfig, anchors: AnchorConstellation) -> None:
        self.config = config
        self.filter = ErrorStateKalmanFilter(config.imu_noise(), config.lever_arm_m, config.covariance_period_s)
        self.noise = config.noise_model()
        self.counters = Counters()
        self.recoveries: list[RecoveryEvent] = []
        self.innovations: list[Innovation] = []
        self.phase = Phase.LEVELLING
        self.initialised_at_s: float | None = None
        self._anchor_position = {i: tuple(float(c) for c in anchors.position_m(i)) for i in anchors.ids}
        margin = config.workspace_margin_m
        self._workspace = (anchors.positions_m.min(axis=0) - margin, anchors.positions_m.max(axis=0) + margin)
        self._last_imu_s: float | None = None
        self._attitude = (1.0, 0.0, 0.0, 0.0)  # before TRACKING: levelled, then gyro-integrated
        self._gyro_bias = (0.0, 0.0, 0.0)
        self._still = _StillDetector(config.still_window_s, config.still_max_gyro_rad_s,
                                     config.still_max_accel_deviation_m_s2)
        self._at_rest = _StillDetector(config.still_window_s, config.rest_max_gyro_rad_s,
                                       config.rest_max_accel_deviation_m_s2)
        # Enough for `fix_window_s` at any real TDOA rate; _fix keeps only the window's share.
        self._recent_tdoa: deque[tuple[float, int, int, float]] = deque(maxlen=_RECENT_TDOA_CAPACITY)
        self._next_fix_s = -math.inf
        self._block_rejected = 0
        self._block_nis: list[float] = []
        self._fusion_suspended = False

    # ----------------------------------------------------------------------------- IMU
    def process_imu(self, time_s: float, accel_m_s2: tuple[float, float, float],
                    gyro_rad_s: tuple[float, float, float]) -> bool:
        """Propagate with one IMU sample; False when the sample was counted and skipped."""
        counters = self.counters
        counters.imu += 1
        # One sum is finite exactly when every term is (barring overflow of absurd values).
        if not math.isfinite(time_s + accel_m_s2[0] + accel_m_s2[1] + accel_m_s2[2]
                             + gyro_rad_s[0] + gyro_rad_s[1] + gyro_rad_s[2]):
            counters.imu_non_finite += 1
            return False
        last = self._last_imu_s
        if last is None:
            self._last_imu_s = time_s
            self._still.add(accel_m_s2, gyro_rad_s, 0.0)
            return True
        dt_s = time_s - last
        if abs(dt_s) > self.config.imu_max_gap_s:
            # Forwards: a long outage; backwards: a bag looped or the clock was reset.
            counters.imu_time_jumps += 1
            self._last_imu_s = time_s
            self._restart_positioning(time_s, f"IMU time jump of {dt_s:+.3f} s")
            return True
        if dt_s <= 0.0:
            if dt_s == 0.0:
                counters.imu_duplicate_stamp += 1
            else:
                counters.imu_backwards_stamp += 1
            return False
        self._last_imu_s = time_s
        if dt_s > self.config.imu_gap_s:
            counters.imu_gaps += 1
        if self.phase is Phase.TRACKING:
            self.filter.predict(accel_m_s2, gyro_rad_s, dt_s)
            if self.config.zero_velocity_updates and self._at_rest.add(accel_m_s2, gyro_rad_s, dt_s) is not None:
                self._zero_velocity_update()
        else:
            self._track_attitude(accel_m_s2, gyro_rad_s, dt_s)
        return True

    def _zero_velocity_update(self) -> None:
        """v = 0 after an at-rest IMU block, unless the filter believes it is moving: the IMU
        alone cannot tell rest from smooth constant-velocity motion."""
        vx, vy, vz = self.filter.velocity_m_s
        if vx * vx + vy * vy + vz * vz <= self.config.rest_max_speed_m_s ** 2:
            self.filter.update_zero_velocity(self.config.zero_velocity_std_m_s ** 2)
            self.counters.zero_velocity_updates += 1

    def _track_attitude(self, accel_m_s2, gyro_rad_s, dt_s: float) -> None:
        bias = self._gyro_bias
        increment = rotation_vector_to_quaternion(*((gyro_rad_s[k] - bias[k]) * dt_s for k in range(3)))
        self._attitude = quaternion_multiply(self._attitude, increment)
        levelled = self._still.add(accel_m_s2, gyro_rad_s, dt_s)
        if levelled is not None:
            mean_accel, mean_gyro = levelled
            if self.phase is Phase.LEVELLING:
                yaw = self.config.initial_yaw_rad
            else:
                yaw = Rotation.from_quat(self._attitude, scalar_first=True).as_euler("ZYX")[0]
            roll = math.atan2(mean_accel[1], mean_accel[2])
            pitch = math.atan2(-mean_accel[0], math.hypot(mean_accel[1], mean_accel[2]))
            attitude = Rotation.from_euler("ZYX", (yaw, pitch, roll)).as_quat(canonical=True, scalar_first=True)
            self._attitude = tuple(attitude.tolist())
            self._gyro_bias = mean_gyro
            if self.phase is Phase.LEVELLING:
                self.phase = Phase.POSITIONING

    # ---------------------------------------------------------------------------- TDOA
    def process_tdoa(self, time_s: float, anchor_a: int, anchor_b: int, distance_diff_m: float,
                     variance_m2: float = 0.0) -> bool:
        """Use one TDOA measurement; False when it was counted and skipped."""
        counters = self.counters
        counters.tdoa += 1
        if not math.isfinite(time_s + distance_diff_m) or math.isnan(variance_m2):
            counters.tdoa_non_finite += 1
            return False
        position_a = self._anchor_position.get(anchor_a)
        position_b = self._anchor_position.get(anchor_b)
        if position_a is None or position_b is None:
            for anchor, position in ((anchor_a, position_a), (anchor_b, position_b)):
                if position is None:
                    counters.tdoa_unknown_anchor[anchor] += 1
            return False
        if anchor_a == anchor_b:
            counters.tdoa_same_anchor += 1
            return False
        if self._last_imu_s is None or time_s < self._last_imu_s - self.config.tdoa_max_lag_s:
            counters.tdoa_stale += 1
            return False
        measurement = (time_s, anchor_a, anchor_b, distance_diff_m)
        if self._recent_tdoa and self._recent_tdoa[-1] == measurement:
            counters.tdoa_duplicate += 1  # fusing a repeated message would count its information twice
            return False
        self._recent_tdoa.append(measurement)
        if self.phase is not Phase.TRACKING:
            counters.tdoa_before_tracking += 1
            fix = self._due_fix(time_s) if self.phase is Phase.POSITIONING else None
            if fix is not None:
                self._start_tracking(time_s, fix)
        elif self._fusion_suspended:
            counters.tdoa_while_suspended += 1
            fix = self._due_fix(time_s)
            if fix is not None:
                self._reset_position(fix)
                self._fusion_suspended = False
                self.recoveries.append(RecoveryEvent(
                    time_s, "a fix explains the recent TDOA again",
                    "fusion resumed, position re-initialised from multilateration"))
        else:
            self._update(time_s, anchor_a, anchor_b, position_a, position_b, distance_diff_m, variance_m2)
        return True

    def _update(self, time_s, anchor_a, anchor_b, position_a, position_b, distance_diff_m, variance_m2) -> None:
        variance = self.noise.variance_m2(anchor_a, anchor_b, variance_m2)
        outcome = self.filter.update_tdoa(position_a, position_b, distance_diff_m, variance,
                                          self.config.tdoa_rejection_threshold)
        pair = (anchor_a, anchor_b)
        counters = self.counters
        if outcome.accepted:
            counters.tdoa_accepted += 1
            counters.pair_accepted[pair] += 1
        else:
            counters.tdoa_rejected += 1
            counters.pair_rejected[pair] += 1
            self._block_rejected += 1
        self.innovations.append(Innovation(time_s, anchor_a, anchor_b, outcome.innovation_m,
                                           outcome.innovation_variance_m2, outcome.accepted))
        self._block_nis.append(outcome.normalised_innovation_squared)
        if len(self._block_nis) >= self.config.lockout_window:
            self._judge_block(time_s)

    def _judge_block(self, time_s: float) -> None:
        rejected_fraction = self._block_rejected / len(self._block_nis)
        median_nis = float(np.median(self._block_nis))
        self._block_rejected = 0
        self._block_nis.clear()
        if rejected_fraction >= self.config.lockout_rejection_fraction:
            cause = f"{rejected_fraction:.0%} of the last {self.config.lockout_window} TDOA rejected"
        elif median_nis > self.config.lockout_median_nis:
            cause = f"median NIS {median_nis:.1f} over the last {self.config.lockout_window} TDOA"
        else:
            return
        fix, candidate = self._fix(time_s)
        if fix is not None:
            self._reset_position(fix)
            action = "position re-initialised from multilateration"
        elif candidate is not None and candidate.inlier_fraction < self.config.fix_min_inlier_fraction:
            # No position explains the recent TDOA: the data are the suspects (ground-phase
            # multipath looks like this), and widening would let them in.
            self._fusion_suspended = True
            self._next_fix_s = time_s + self.config.fix_interval_s
            action = (f"state kept, TDOA fusion suspended until a fix explains the data: no position "
                      f"explains the recent TDOA (best fix {candidate.inlier_fraction:.0%} inliers)")
        else:
            self.filter.widen(slice(0, 6), self.config.recovery_std_m ** 2)
            action = f"position/velocity covariance widened to {self.config.recovery_std_m:g} m, m/s std"
        self.recoveries.append(RecoveryEvent(time_s, cause, action))

    # ------------------------------------------------------------------ initialisation
    def _due_fix(self, time_s: float) -> PositionFix | None:
        """A passing fix when one is due (at most every `fix_interval_s`), else None."""
        if time_s < self._next_fix_s:
            return None
        self._next_fix_s = time_s + self.config.fix_interval_s
        return self._fix(time_s)[0]

    def _fix(self, time_s: float) -> tuple[PositionFix | None, PositionFix | None]:
        """(fix, candidate): a multilateration fix of the recent TDOA when it passes the
        acceptance tests, and the best candidate whether or not it passed (None when the
        window held too few measurements to solve)."""
        horizon = time_s - self.config.fix_window_s
        window = [entry for entry in self._recent_tdoa if entry[0] >= horizon]
        if len(window) < self.config.fix_min_pairs:
            return None, None
        anchor_a = np.array([self._anchor_position[entry[1]] for entry in window])
        anchor_b = np.array([self._anchor_position[entry[2]] for entry in window])
        pairs = np.array([entry[1:3] for entry in window])
        measured = np.array([entry[3] for entry in window])
        config = self.config
        candidate = multilaterate(anchor_a, anchor_b, measured, pairs, *self._workspace,
                                  config.fix_inlier_threshold_m, config.tdoa_std_m)
        passed = (candidate is not None and candidate.inlier_fraction >= config.fix_min_inlier_fraction
                  and candidate.n_pairs >= config.fix_min_pairs)
        return (candidate if passed else None), candidate

    def _start_tracking(self, time_s: float, fix: PositionFix) -> None:
        config = self.config
        roll_pitch_var = config.initial_roll_pitch_std_rad ** 2
        variances = np.concatenate([
            np.zeros(3), np.full(3, config.initial_velocity_std_m_s ** 2),
            [roll_pitch_var, roll_pitch_var, config.initial_yaw_std_rad ** 2],
            np.full(3, config.initial_accel_bias_std_m_s2 ** 2), np.full(3, config.initial_gyro_bias_std_rad_s ** 2),
        ])
        covariance = np.diag(variances)
        covariance[:3, :3] = self._position_covariance_of(fix)
        self.filter.reset(self._position_of_imu(fix, self._attitude), (0.0, 0.0, 0.0), self._attitude,
                          (0.0, 0.0, 0.0), self._gyro_bias, covariance)
        self.phase = Phase.TRACKING
        if self.initialised_at_s is None:
            self.initialised_at_s = time_s

    def _reset_position(self, fix: PositionFix) -> None:
        """Re-initialise position and velocity; attitude and biases keep their estimates."""
        filt = self.filter
        covariance = filt.covariance
        kept = covariance[6:, 6:].copy()
        covariance[:] = 0.0
        covariance[6:, 6:] = kept
        covariance[:3, :3] = self._position_covariance_of(fix)
        covariance[3:6, 3:6] = np.eye(3) * self.config.initial_velocity_std_m_s ** 2
        filt.position_m = list(self._position_of_imu(fix, filt.quaternion))
        filt.velocity_m_s = [0.0, 0.0, 0.0]

    def _restart_positioning(self, time_s: float, cause: str) -> None:
        if self.phase is Phase.TRACKING:
            self._attitude = self.filter.quaternion
            self._gyro_bias = tuple(self.filter.gyro_bias_rad_s)
            self.phase = Phase.POSITIONING
            self.recoveries.append(RecoveryEvent(time_s, cause, "waiting for a new multilateration fix"))
        self._recent_tdoa.clear()
        self._fusion_suspended = False
        self._next_fix_s = -math.inf
        self._block_rejected = 0
        self._block_nis.clear()

    def _position_covariance_of(self, fix: PositionFix) -> np.ndarray:
        """The fix's covariance with `fix_min_position_std_m`² added to its diagonal."""
        floor = self.config.fix_min_position_std_m ** 2
        return fix.covariance_m2 + np.eye(3) * floor

    def _position_of_imu(self, fix: PositionFix, attitude) -> tuple[float, float, float]:
        """The fix locates the antenna; the state is the IMU: subtract R l."""
        r = quaternion_to_matrix(*attitude)
        lx, ly, lz = self.config.lever_arm_m
        return tuple(float(fix.position_m[i] - (r[3 * i] * lx + r[3 * i + 1] * ly + r[3 * i + 2] * lz))
                     for i in range(3))


class _StillDetector:
    """Judges consecutive IMU blocks of `still_window_s`: still when the mean rate is small
    and the specific force has gravity's magnitude with little spread.

    Block statistics, not per-sample limits: a Crazyflie on the ground with its motors
    spinning vibrates well beyond any per-sample limit while its mean is still gravity.
    """

    def __init__(self, window_s: float, max_gyro_rad_s: float, max_accel_deviation_m_s2: float) -> None:
        self._window_s = window_s
        self._max_gyro = max_gyro_rad_s
        self._max_accel_deviation = max_accel_deviation_m_s2
        self._reset()

    def _reset(self) -> None:
        self._duration_s = 0.0
        self._count = 0
        self._accel_sum = [0.0, 0.0, 0.0]
        self._gyro_sum = [0.0, 0.0, 0.0]
        self._gyro_norm_sum = 0.0
        self._accel_norm_sum = 0.0
        self._accel_norm_square_sum = 0.0

    def add(self, accel, gyro, dt_s: float):
        """Returns (mean accel, mean gyro) at the end of a still block, else None."""
        self._duration_s += dt_s
        self._count += 1
        accel_norm = math.sqrt(accel[0] ** 2 + accel[1] ** 2 + accel[2] ** 2)
        self._accel_norm_sum += accel_norm
        self._accel_norm_square_sum += accel_norm * accel_norm
        self._gyro_norm_sum += math.sqrt(gyro[0] ** 2 + gyro[1] ** 2 + gyro[2] ** 2)
        for k in range(3):
            self._accel_sum[k] += accel[k]
            self._gyro_sum[k] += gyro[k]
        if self._duration_s < self._window_s:
            return None
        n = self._count
        mean_accel = tuple(s / n for s in self._accel_sum)
        mean_gyro = tuple(s / n for s in self._gyro_sum)
        mean_norm = self._accel_norm_sum / n
        spread = math.sqrt(max(self._accel_norm_square_sum / n - mean_norm * mean_norm, 0.0))
        still = (self._gyro_norm_sum / n <= self._max_gyro
                 and abs(math.sqrt(sum(a * a for a in mean_accel)) - GRAVITY_M_S2) <= self._max_accel_deviation
                 and spread <= self._max_accel_deviation)
        self._reset()
        return (mean_accel, mean_gyro) if still else None
