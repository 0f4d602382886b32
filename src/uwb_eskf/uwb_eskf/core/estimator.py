"""The estimator around the ESKF: phases, self-initialisation, lock-out recovery, rest.

Feed IMU samples and TDOA measurements in arrival order (`process_imu`, `process_tdoa`; a
`MeasurementRunner` does it for a live node and a replay alike). Three phases:

- LEVELLING: a quasi-static IMU block of `still_window_s` gives roll/pitch, a block at rest
  the gyro bias too (`AttitudeBootstrap`);
- POSITIONING: the gyro carries the attitude and a multilateration fix of the recent TDOA is
  tried every `fix_interval_s`; only a fix that explains most of them starts the filter, or,
  at rest, one that explains a majority and agrees with an earlier window's (`FixScheduler`);
- TRACKING: IMU propagation and robust scalar TDOA updates (`ErrorStateKalmanFilter`: full
  weight up to `tdoa_full_weight_threshold`, a falling weight beyond, rejection past
  `tdoa_rejection_threshold`), per-anchor NLOS bias states when `anchor_bias_std_m` > 0,
  and zero-velocity and zero-rate updates after every at-rest block. It never stops
  listening: a suspect block of updates (`LockoutMonitor`) makes it check the state against
  a multilateration fix, and only a fix that explains the data and disagrees with the state
  (`fix_disagreement_threshold`) re-initialises it: the position alone when a fix 0.9 s
  earlier disagreed by as much, the IMU's bias and velocity too when the disagreement grew
  (`judge_drift`); a stretch of `max_unfused_s` without a fused TDOA while four or more
  pairs arrive (`FusionWatch`) re-initialises from a passing fix, or widens the
  position/velocity covariance so that the data get in again.

Every recovery, reset and set pose is recorded with its cause in `recoveries`; bad input is
counted in `counters` (`InputGate`; `snapshot` copies them) and never raises. `innovations`
collects every update until the runner drains it into its `Step` (`drain_innovations`), so a
live node's memory stays flat.
"""

from __future__ import annotations

import copy
import enum
import math
from collections import deque

import numpy as np

from uwb_common.core.anchors import AnchorConstellation
from uwb_eskf.core.config import EskfConfig
from uwb_eskf.core.disagreement import Culprit, Sighting, judge_drift
from uwb_eskf.core.eskf import (
    STATE_SIZE,
    AnchorBiases,
    ErrorState,
    ErrorStateKalmanFilter,
    lever_arm_in_world_m,
    quaternion_to_matrix,
)
from uwb_eskf.core.fixes import FixScheduler
from uwb_eskf.core.input_gate import ImuVerdict, InputGate
from uwb_eskf.core.levelling import AttitudeBootstrap
from uwb_eskf.core.lockout import FusionWatch, LockoutMonitor
from uwb_eskf.core.measurements import ImuSample, TdoaMeasurement
from uwb_eskf.core.multilateration import PositionFix
from uwb_eskf.core.records import Counters, Innovation, RecoveryEvent
from uwb_eskf.core.still import ImuBlock, ImuBlocks


class Phase(enum.Enum):
    LEVELLING = "levelling"
    POSITIONING = "positioning"
    TRACKING = "tracking"


class UwbImuEstimator:
    def __init__(self, config: EskfConfig, anchors: AnchorConstellation) -> None:
        self.config = config
        self.noise = config.noise_model()
        self.counters = Counters()
        self.recoveries: list[RecoveryEvent] = []
        self.innovations: list[Innovation] = []
        self.initialised_at_s: float | None = None
        self._gate = InputGate(config, anchors, self.counters)
        self._fixes = FixScheduler(config, self._gate.anchor_position)
        self._lockout = LockoutMonitor(config)
        self._unfused = FusionWatch(config.max_unfused_s)
        # Index of each anchor's bias state (None for all: no bias states).
        with_biases = config.anchor_bias_std_m > 0
        self._bias_index = {anchor: index if with_biases else None for index, anchor in enumerate(anchors.ids)}
        self._anchor_biases = (AnchorBiases(len(anchors.ids), config.anchor_bias_std_m,
                                            config.anchor_bias_time_constant_s) if with_biases else None)
        # The state's antenna position (time s, m) after each IMU block: what earlier fixes are compared with.
        reach_s = (_EARLIER_WINDOWS + 2) * config.fix_window_s
        self._track: deque[tuple[float, np.ndarray]] = deque(maxlen=math.ceil(reach_s / config.still_window_s) + 1)
        self._rest_limits = config.rest_limits()
        self._blocks = ImuBlocks(config.still_window_s)
        self._start_over()

    def _start_over(self) -> None:
        """Everything the data taught forgotten (counters and the event log are kept)."""
        config = self.config
        self.filter = ErrorStateKalmanFilter(config.imu_noise(), config.lever_arm_m, config.covariance_period_s,
                                             self._anchor_biases, config.rectification())
        self.phase = Phase.LEVELLING
        self._bootstrap = AttitudeBootstrap(config)
        self._fixes.clear()
        self._lockout.clear()
        self._unfused.restart(None)
        self._blocks.clear()

    @property
    def time_s(self) -> float | None:
        """The stamp of the last IMU sample used: the time of the state."""
        return self._gate.last_imu_s

    @property
    def longest_unfused(self):
        """The longest stretch in tracking without a fused TDOA while four or more pairs arrived."""
        return self._unfused.longest

    def snapshot(self) -> Counters:
        """The counts as of now (a copy: later input does not change it)."""
        return copy.deepcopy(self.counters)

    def drain_innovations(self) -> list[Innovation]:
        """The innovations since the last drain (oldest first); the estimator forgets them."""
        drained, self.innovations = self.innovations, []
        return drained

    # ------------------------------------------------------------------ commands
    def reset(self, cause: str) -> None:
        """Start again from levelling, as if just started."""
        self._start_over()
        self._record(cause, "estimator reset: levelling, then a new multilateration fix")

    def set_pose(self, position_m, quaternion, pose_covariance: np.ndarray) -> None:
        """Track from this pose: IMU position (m) and attitude (w-first, body→world) with
        the 6×6 covariance of (position, attitude error in the world frame), as
        PoseWithCovariance holds it; all zeros means the configured initial uncertainty.
        Velocity restarts at zero; the biases keep their estimates. ValueError when the
        pose or its covariance is unusable."""
        position = [float(value) for value in position_m]
        w, x, y, z = (float(value) for value in quaternion)
        norm = math.sqrt(w * w + x * x + y * y + z * z)
        covariance = np.asarray(pose_covariance, dtype=float)
        if not (all(map(math.isfinite, position)) and math.isfinite(norm) and norm > 1e-6):
            raise ValueError("the pose must have a finite position and a non-zero quaternion")
        if covariance.shape != (6, 6) or not np.all(np.isfinite(covariance)):
            raise ValueError("the pose covariance must be a finite 6×6 matrix")
        attitude = (w / norm, x / norm, y / norm, z / norm)
        if not covariance.any():
            covariance = np.diag(np.concatenate([np.full(3, self.config.fix_min_position_std_m ** 2),
                                                 self._initial_attitude_variances()]))
        elif np.linalg.eigvalsh(0.5 * (covariance + covariance.T)).min() <= 0.0:
            raise ValueError("the pose covariance must be positive definite (or all zeros for the defaults)")
        # The state's attitude error is local (q ⊗ Exp(δθ)): δθ = Rᵀ δθ_world.
        rotation = np.array(quaternion_to_matrix(*attitude)).reshape(3, 3)
        to_local = np.eye(6)
        to_local[3:, 3:] = rotation.T
        pose_covariance_local = to_local @ covariance @ to_local.T
        accel_bias, gyro_bias = self._bias_estimates()
        full = self._initial_covariance()
        full[np.ix_(ErrorState.POSE, ErrorState.POSE)] = pose_covariance_local
        self.filter.reset(position, (0.0, 0.0, 0.0), attitude, accel_bias, gyro_bias, full)
        self._enter_tracking()
        self._record("set_pose requested", f"state set to position {np.round(position, 3).tolist()} m")

    # ---------------------------------------------------------------------- IMU
    def process_imu(self, sample: ImuSample) -> bool:
        """Propagate with one IMU sample; False when the sample was counted and skipped."""
        _, accel_m_s2, gyro_rad_s, _ = sample
        verdict, dt_s = self._gate.check_imu(sample.time_s, accel_m_s2, gyro_rad_s)
        if verdict is ImuVerdict.USE:
            if self.phase is Phase.TRACKING:
                self.filter.predict(accel_m_s2, gyro_rad_s, dt_s)
                block = self._blocks.add(accel_m_s2, gyro_rad_s, dt_s)
                if block is not None:
                    self._measured_imu_block(block)
            else:
                self._bootstrap.add(accel_m_s2, gyro_rad_s, dt_s)
                if self.phase is Phase.LEVELLING and self._bootstrap.levelled:
                    self.phase = Phase.POSITIONING
            return True
        if verdict is ImuVerdict.TIME_JUMP:
            self._on_time_jump(f"IMU time jump of {dt_s:+.3f} s", dt_s)
        return verdict is not ImuVerdict.SKIP

    def _on_time_jump(self, cause: str, dt_s: float) -> None:
        if self.config.reset_on_time_jump_back and dt_s < 0:
            self.reset(cause)
        elif self.phase is Phase.TRACKING:
            # An outage: the attitude is still good, the position is not.
            self._bootstrap.continue_from(self.filter.quaternion, tuple(self.filter.gyro_bias_rad_s))
            self._restart_positioning()
            self._record(cause, "waiting for a new multilateration fix")
        else:
            self._fixes.clear()

    def _measured_imu_block(self, block: ImuBlock) -> None:
        """The vibration measured on the block scales the rectified accelerometer offset from
        now on; a block at rest pins velocity and rate."""
        config = self.config
        self.filter.set_vibration(block.noise_std[:3])
        self._track.append((self._gate.last_imu_s, self._antenna_position()))
        if config.zero_velocity_updates and block.at_rest(self._rest_limits):
            self._rest_update(block.mean_gyro_rad_s)

    def _rest_update(self, mean_rate_rad_s) -> None:
        """v = 0 and ω = 0 (the gyro reads its bias) after an at-rest IMU block, unless the
        filter believes it is moving: the IMU alone cannot tell rest from smooth
        constant-velocity motion."""
        config = self.config
        vx, vy, vz = self.filter.velocity_m_s
        if vx * vx + vy * vy + vz * vz <= config.rest_max_speed_m_s ** 2:
            self.filter.update_zero_velocity(config.zero_velocity_std_m_s ** 2)
            # The block's mean rate has the gyro's white noise averaged over the block.
            self.filter.update_zero_rate(mean_rate_rad_s, config.gyro_noise_density ** 2 / config.still_window_s)
            self.counters.zero_velocity_updates += 1

    # --------------------------------------------------------------------- TDOA
    def process_tdoa(self, measurement: TdoaMeasurement) -> bool:
        """Use one TDOA measurement; False when it was counted and skipped."""
        time_s = measurement.time_s
        anchors = self._gate.check_tdoa(measurement)
        if anchors is None:
            return False
        self._fixes.record(measurement)
        if self.phase is Phase.TRACKING:
            self._update(measurement, *anchors)
        else:
            self.counters.tdoa_before_tracking += 1
            fix = self._fixes.due_fix(time_s, self._bootstrap.at_rest) if self.phase is Phase.POSITIONING else None
            if fix is not None:
                self._start_tracking(time_s, fix)
        return True

    def _update(self, measurement: TdoaMeasurement, position_a, position_b) -> None:
        time_s, anchor_a, anchor_b, distance_diff_m, variance_m2 = measurement
        config = self.config
        pair = (anchor_a, anchor_b)
        variance = self.noise.variance_m2(anchor_a, anchor_b, variance_m2)
        innovation_m, innovation_variance_m2, weight = self.filter.update_tdoa(
            position_a, position_b, distance_diff_m, variance, rejection_threshold=config.tdoa_rejection_threshold,
            full_weight_threshold=config.tdoa_full_weight_threshold, lag_s=self._gate.last_imu_s - time_s,
            bias_a=self._bias_index[anchor_a], bias_b=self._bias_index[anchor_b])
        counters = self.counters
        if weight > 0.0:
            counters.tdoa_accepted += 1
            counters.tdoa_full_weight += weight == 1.0
            counters.pair_accepted[pair] += 1
            self._unfused.fused(time_s)
        else:
            counters.tdoa_rejected += 1
            counters.pair_rejected[pair] += 1
            if self._unfused.not_fused(time_s, pair, "every TDOA rejected by the gate"):
                self._recover_unfused(time_s)
        innovation = Innovation(time_s, anchor_a, anchor_b, innovation_m, innovation_variance_m2, weight)
        self.innovations.append(innovation)
        cause = self._lockout.add(innovation.nis, weight > 0.0)
        if cause is not None:
            self._check_against_a_fix(time_s, cause)

    def _check_against_a_fix(self, time_s: float, cause: str) -> None:
        """A suspect block: re-initialise only if a fix explains the data and disagrees, and
        only what is wrong (`judge_drift`). When no fix explains them, nothing proves the state
        wrong: the data are the suspects (on the UTIL flights: the ground after landing, where
        TDOA are off by metres), the robust weights keep them outweighed, and widening the
        covariance would let them in (tried: it doubled the whole-flight RMSE)."""
        fix = self._fixes.fix(time_s, self._antenna_position())[0]
        if fix is None:
            return
        distance = self._disagreement(fix)
        if distance <= self.config.fix_disagreement_threshold:
            return
        newest = self._sighting(time_s, fix)
        earlier = self._earlier_sighting(time_s - _EARLIER_WINDOWS * self.config.fix_window_s)
        verdict = judge_drift(earlier, newest)
        action = self._re_initialise(fix, verdict.culprit, earlier, newest)
        self._record(cause, f"{verdict.evidence}; position re-initialised from a fix {distance:.1f} std from "
                            f"the state, {action}")

    def _re_initialise(self, fix: PositionFix, culprit: Culprit, earlier: Sighting | None, newest: Sighting) -> str:
        """The position from the fix; for the IMU's drift the velocity corrected by it and the
        accelerometer bias opened to the data too. Returns what else was done, in words."""
        if culprit is Culprit.POSITION:
            self._reset_position(fix, self.filter.velocity_m_s)
            return "velocity kept"
        # The disagreement grows at the velocity error's mean over the two windows.
        drift_m_s = (newest.disagreement_m - earlier.disagreement_m) / (newest.time_s - earlier.time_s)
        self._reset_position(fix, np.array(self.filter.velocity_m_s) + drift_m_s)
        bias_std = self.config.recovery_accel_bias_std_m_s2
        self.filter.widen(ErrorState.ACCEL_BIAS, bias_std * bias_std)
        return f"velocity from the drift, accelerometer bias std widened to {bias_std:g} m/s²"

    def _sighting(self, time_s: float, fix: PositionFix) -> Sighting:
        """The fix of the window up to `time_s` and the state's antenna position at its middle."""
        middle_s = time_s - 0.5 * self.config.fix_window_s
        times = [stamp for stamp, _ in self._track] + [self._gate.last_imu_s]
        positions = np.array([position for _, position in self._track] + [self._antenna_position()])
        state_m = np.array([np.interp(middle_s, times, positions[:, axis]) for axis in range(3)])
        return Sighting(middle_s, fix.position_m, self._position_covariance_of(fix), state_m)

    def _earlier_sighting(self, time_s: float) -> Sighting | None:
        """The sighting of the window up to `time_s` when the track reaches back to it and its
        fix passes, else None."""
        if not self._track or self._track[0][0] > time_s - self.config.fix_window_s:
            return None
        fix = self._fixes.fix(time_s, self._antenna_position(), until_s=time_s)[0]
        return None if fix is None else self._sighting(time_s, fix)

    def _recover_unfused(self, time_s: float) -> None:
        fix = self._fixes.fix(time_s, self._antenna_position())[0]
        cause = f"no TDOA fused for {self.config.max_unfused_s:g} s"
        if fix is not None:
            self._reset_position(fix, (0.0, 0.0, 0.0))
            self._record(cause, "position re-initialised from multilateration")
        else:
            self.filter.widen(ErrorState.POSITION_VELOCITY, self.config.recovery_std_m ** 2)
            self._record(cause, f"no fix explains the data: position/velocity covariance widened to "
                                f"{self.config.recovery_std_m:g} m, m/s std")
        self._unfused.restart(time_s)

    def _antenna_position(self) -> np.ndarray:
        return np.array(self.filter.antenna_position_m())

    def _disagreement(self, fix: PositionFix) -> float:
        """Mahalanobis distance between the fix and the state's antenna position."""
        difference = fix.position_m - self._antenna_position()
        position = ErrorState.POSITION
        combined = self._position_covariance_of(fix) + self.filter.propagated_covariance[position, position]
        return float(np.sqrt(difference @ np.linalg.solve(combined, difference)))

    # ------------------------------------------------------------------ (re)initialisation
    def _start_tracking(self, time_s: float, fix: PositionFix) -> None:
        covariance = self._initial_covariance()
        position = ErrorState.POSITION
        covariance[position, position] = self._position_covariance_of(fix)
        attitude = self._bootstrap.attitude
        self.filter.reset(self._position_of_imu(fix, attitude), (0.0, 0.0, 0.0), attitude,
                          (0.0, 0.0, 0.0), self._bootstrap.gyro_bias_rad_s, covariance)
        self._enter_tracking()

    def _enter_tracking(self) -> None:
        self.phase = Phase.TRACKING
        self._lockout.clear()
        self._track.clear()
        self._unfused.restart(self._gate.last_imu_s)
        self._blocks.clear()
        if self.initialised_at_s is None:
            self.initialised_at_s = self._gate.last_imu_s

    def _initial_attitude_variances(self) -> np.ndarray:
        roll_pitch = self.config.initial_roll_pitch_std_rad ** 2
        return np.array([roll_pitch, roll_pitch, self.config.initial_yaw_std_rad ** 2])

    def _initial_covariance(self) -> np.ndarray:
        """Diagonal: position 0 (the caller sets it), the configured initial velocity,
        attitude and IMU bias uncertainties, the anchor biases at their stationary std and the
        rectification coefficients at their prior's."""
        config = self.config
        return np.diag(np.concatenate([
            np.zeros(3), np.full(3, config.initial_velocity_std_m_s ** 2), self._initial_attitude_variances(),
            np.full(3, config.initial_accel_bias_std_m_s2 ** 2), np.full(3, config.initial_gyro_bias_std_rad_s ** 2),
            np.full(len(self.filter.anchor_bias_m), config.anchor_bias_std_m ** 2),
            np.full(self.filter.size - STATE_SIZE - len(self.filter.anchor_bias_m),
                    config.accel_rectification_std ** 2),
        ]))

    def _bias_estimates(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        if self.phase is Phase.TRACKING:
            return tuple(self.filter.accel_bias_m_s2), tuple(self.filter.gyro_bias_rad_s)
        return (0.0, 0.0, 0.0), self._bootstrap.gyro_bias_rad_s

    def _reset_position(self, fix: PositionFix, velocity_m_s) -> None:
        """Re-initialise position and velocity (to `velocity_m_s`, with the initial velocity
        std); attitude and biases keep their estimates."""
        filt = self.filter
        covariance = filt.covariance
        position, velocity, rest = ErrorState.POSITION, ErrorState.VELOCITY, slice(ErrorState.ATTITUDE.start, None)
        kept = covariance[rest, rest].copy()
        covariance[:] = 0.0
        covariance[rest, rest] = kept
        covariance[position, position] = self._position_covariance_of(fix)
        covariance[velocity, velocity] = np.eye(3) * self.config.initial_velocity_std_m_s ** 2
        before_m = self._antenna_position()
        filt.position_m = list(self._position_of_imu(fix, filt.quaternion))
        filt.velocity_m_s = [float(value) for value in velocity_m_s]
        # The track as the state after the jump would have run it: a drift that goes on after a
        # re-initialisation still shows as a growing disagreement against an earlier fix.
        jump_m = self._antenna_position() - before_m
        self._track = deque(((stamp, position + jump_m) for stamp, position in self._track), self._track.maxlen)

    def _restart_positioning(self) -> None:
        self.phase = Phase.POSITIONING
        self._fixes.clear()
        self._lockout.clear()
        self._unfused.restart(None)

    def _record(self, cause: str, action: str) -> None:
        self.recoveries.append(RecoveryEvent(self._gate.last_imu_s or 0.0, cause, action))

    def _position_covariance_of(self, fix: PositionFix) -> np.ndarray:
        """The fix's covariance with `fix_min_position_std_m`² added to its diagonal."""
        floor = self.config.fix_min_position_std_m ** 2
        return fix.covariance_m2 + np.eye(3) * floor

    def _position_of_imu(self, fix: PositionFix, attitude) -> tuple[float, float, float]:
        """The fix locates the antenna; the state is the IMU: subtract R l."""
        arm = lever_arm_in_world_m(attitude, self.config.lever_arm_m)
        return tuple(float(fix.position_m[i] - arm[i]) for i in range(3))


_EARLIER_WINDOWS = 3  # the earlier fix's window ends this many fix windows before the newest's
