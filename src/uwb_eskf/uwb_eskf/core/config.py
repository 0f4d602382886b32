"""Every tunable of the estimator, with units, defaults and validation.

`EskfConfig.from_parameters` reads the `ros__parameters` mapping of a ROS params file
(`config/eskf.yaml`, node `eskf_node`), so the replay tool and the node share one file.
Anchor pairs are flat integer lists [a0, b0, a1, b1, ...] because ROS parameters cannot
hold lists of lists.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from uwb_common.core.errors import ConfigurationError
from uwb_eskf.core.eskf import ImuNoise
from uwb_eskf.core.noise import TdoaNoiseModel

PARAMS_FILE_NODE = "eskf_node"


@dataclass(frozen=True)
class EskfConfig:
    # IMU → UWB antenna, body frame (UTIL dataset devkit value).
    lever_arm_m: tuple[float, float, float] = (-0.01245, 0.00127, 0.0908)
    accel_noise_density: float = 0.02  # m/s²/√Hz
    gyro_noise_density: float = 0.002  # rad/s/√Hz
    accel_bias_random_walk: float = 0.005  # m/s³/√Hz
    gyro_bias_random_walk: float = 0.0002  # rad/s²/√Hz
    # Propagate the covariance at most this often (the nominal state follows every sample).
    covariance_period_s: float = 0.0
    tdoa_std_m: float = 0.1
    # Γ, flat [a, b, ...]; pairs outside it get `outside_nominal_variance_m2` when Γ is set.
    nominal_pairs: tuple[int, ...] = ()
    outside_nominal_variance_m2: float = 0.025
    # Per-pair standard deviations: flat pairs and one std (m) per pair.
    tdoa_std_override_pairs: tuple[int, ...] = ()
    tdoa_std_override_m: tuple[float, ...] = ()
    # Mahalanobis distance |r|/√S above which a TDOA is rejected (compared as r²/S > t²).
    tdoa_rejection_threshold: float = 3.0
    # A TDOA stamped this long before the newest IMU sample is too old to fuse.
    tdoa_max_lag_s: float = 0.05
    imu_gap_s: float = 0.01  # longer IMU intervals are counted as gaps (still propagated)
    imu_max_gap_s: float = 0.5  # longer: a time jump; the position is initialised again

    # Self-initialisation.
    initial_yaw_rad: float = 0.0
    initial_yaw_std_rad: float = 0.2
    initial_roll_pitch_std_rad: float = 0.05
    initial_velocity_std_m_s: float = 0.5
    initial_accel_bias_std_m_s2: float = 0.2
    initial_gyro_bias_std_rad_s: float = 0.01
    still_window_s: float = 0.2
    still_max_gyro_rad_s: float = 0.1
    still_max_accel_deviation_m_s2: float = 0.5
    # At rest (zero-velocity updates while tracking): block limits like still_* but far
    # stricter, met on the ground with motors off and by no block of the UTIL flights.
    zero_velocity_updates: bool = True
    rest_max_gyro_rad_s: float = 0.04
    rest_max_accel_deviation_m_s2: float = 0.1
    zero_velocity_std_m_s: float = 0.02
    rest_max_speed_m_s: float = 0.3  # no zero-velocity update while the estimate moves faster
    fix_window_s: float = 0.3
    fix_interval_s: float = 0.1
    fix_inlier_threshold_m: float = 0.3
    fix_min_inlier_fraction: float = 0.8
    fix_min_pairs: int = 6
    fix_min_position_std_m: float = 0.1
    workspace_margin_m: float = 0.5  # around the anchors' bounding box

    # Lock-out detection and recovery, judged over consecutive blocks of TDOA updates.
    lockout_window: int = 40
    lockout_rejection_fraction: float = 0.6
    lockout_median_nis: float = 3.0  # median of χ²(1) is 0.455
    # Without a usable fix, position (m) and velocity (m/s) std are widened to at least this.
    recovery_std_m: float = 1.0

    tdoa_overrides: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _validate(self)
        pairs = _pairs(self.tdoa_std_override_pairs, "tdoa_std_override_pairs")
        if len(pairs) != len(self.tdoa_std_override_m):
            raise ConfigurationError(
                f"tdoa_std_override_m has {len(self.tdoa_std_override_m)} values for {len(pairs)} pairs"
            )
        object.__setattr__(self, "tdoa_overrides", dict(zip(pairs, self.tdoa_std_override_m, strict=True)))

    @classmethod
    def from_parameters(cls, parameters: Mapping[str, object], source: str = "parameters") -> EskfConfig:
        known = {f.name: f for f in dataclasses.fields(cls) if f.init}
        unknown = sorted(set(parameters) - set(known))
        if unknown:
            raise ConfigurationError(f"{source}: unknown parameter(s) {unknown}; known: {sorted(known)}")
        values = {}
        for name, value in parameters.items():
            default = known[name].default
            values[name] = tuple(value) if isinstance(default, tuple) and isinstance(value, Sequence) else value
        try:
            return cls(**values)
        except ConfigurationError as error:
            raise ConfigurationError(f"{source}: {error}") from None

    def imu_noise(self) -> ImuNoise:
        return ImuNoise(self.accel_noise_density, self.gyro_noise_density,
                        self.accel_bias_random_walk, self.gyro_bias_random_walk)

    def noise_model(self) -> TdoaNoiseModel:
        return TdoaNoiseModel(self.tdoa_std_m, _pairs(self.nominal_pairs, "nominal_pairs"),
                              self.outside_nominal_variance_m2, self.tdoa_overrides)


def _pairs(flat: Sequence[int], name: str) -> list[tuple[int, int]]:
    if len(flat) % 2:
        raise ConfigurationError(f"{name} must list anchor pairs flat [a, b, ...]: odd length {len(flat)}")
    return [(int(flat[k]), int(flat[k + 1])) for k in range(0, len(flat), 2)]


_POSITIVE = ("accel_noise_density", "gyro_noise_density", "accel_bias_random_walk", "gyro_bias_random_walk",
             "tdoa_std_m", "outside_nominal_variance_m2", "tdoa_rejection_threshold", "tdoa_max_lag_s",
             "imu_gap_s", "imu_max_gap_s", "initial_yaw_std_rad", "initial_roll_pitch_std_rad",
             "initial_velocity_std_m_s", "initial_accel_bias_std_m_s2", "initial_gyro_bias_std_rad_s",
             "still_window_s", "still_max_gyro_rad_s", "still_max_accel_deviation_m_s2", "rest_max_gyro_rad_s",
             "rest_max_accel_deviation_m_s2", "zero_velocity_std_m_s", "rest_max_speed_m_s", "fix_window_s",
             "fix_interval_s", "fix_inlier_threshold_m", "fix_min_position_std_m", "lockout_median_nis",
              "recovery_std_m")


def _validate(config: EskfConfig) -> None:
    for name in _POSITIVE:
        value = getattr(config, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
            raise ConfigurationError(f"'{name}' must be a finite number > 0, got {value!r}")
    if len(config.lever_arm_m) != 3 or not all(math.isfinite(v) for v in config.lever_arm_m):
        raise ConfigurationError(f"'lever_arm_m' must be 3 finite numbers, got {config.lever_arm_m!r}")
    if any(not (math.isfinite(s) and s > 0) for s in config.tdoa_std_override_m):
        raise ConfigurationError(f"'tdoa_std_override_m' must all be > 0, got {config.tdoa_std_override_m!r}")
    if not 0 < config.fix_min_inlier_fraction <= 1 or not 0 < config.lockout_rejection_fraction <= 1:
        raise ConfigurationError("'fix_min_inlier_fraction' and 'lockout_rejection_fraction' must be in (0, 1]")
    if config.fix_min_pairs < 3 or config.lockout_window < 5:
        raise ConfigurationError("'fix_min_pairs' must be ≥ 3 and 'lockout_window' ≥ 5")
    if config.workspace_margin_m < 0 or not 0 <= config.covariance_period_s <= 0.05:
        raise ConfigurationError("'workspace_margin_m' must be ≥ 0 and 'covariance_period_s' in [0, 0.05]")
    if config.imu_max_gap_s <= config.imu_gap_s:
        raise ConfigurationError("'imu_max_gap_s' must exceed 'imu_gap_s'")
