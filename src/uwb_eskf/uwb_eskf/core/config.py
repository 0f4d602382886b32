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
from dataclasses import dataclass

from uwb_common.core.anchors import MAX_ANCHOR_ID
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

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if isinstance(f.default, tuple) and isinstance(getattr(self, f.name), list):
                object.__setattr__(self, f.name, tuple(getattr(self, f.name)))  # YAML gives lists
        _validate(self)

    @classmethod
    def from_parameters(cls, parameters: Mapping[str, object], source: str = "parameters") -> EskfConfig:
        """The config of a `ros__parameters` mapping; errors start with `source` (the file)."""
        if not isinstance(parameters, Mapping):
            raise ConfigurationError(f"{source}: expected a mapping of parameter names to values")
        known = sorted(f.name for f in dataclasses.fields(cls))
        unknown = sorted(set(parameters) - set(known))
        if unknown:
            raise ConfigurationError(f"{source}: unknown parameter(s) {unknown}; known: {known}")
        try:
            return cls(**parameters)
        except ConfigurationError as error:
            raise ConfigurationError(f"{source}: {error}") from None

    def imu_noise(self) -> ImuNoise:
        return ImuNoise(self.accel_noise_density, self.gyro_noise_density,
                        self.accel_bias_random_walk, self.gyro_bias_random_walk)

    def noise_model(self) -> TdoaNoiseModel:
        overrides = dict(zip(_pairs(self.tdoa_std_override_pairs), self.tdoa_std_override_m, strict=True))
        return TdoaNoiseModel(self.tdoa_std_m, _pairs(self.nominal_pairs), self.outside_nominal_variance_m2, overrides)


def _pairs(flat: Sequence[int]) -> list[tuple[int, int]]:
    return [(flat[k], flat[k + 1]) for k in range(0, len(flat), 2)]


_POSITIVE = ("accel_noise_density", "gyro_noise_density", "accel_bias_random_walk", "gyro_bias_random_walk",
             "tdoa_std_m", "outside_nominal_variance_m2", "tdoa_rejection_threshold", "tdoa_max_lag_s",
             "imu_gap_s", "imu_max_gap_s", "initial_yaw_std_rad", "initial_roll_pitch_std_rad",
             "initial_velocity_std_m_s", "initial_accel_bias_std_m_s2", "initial_gyro_bias_std_rad_s",
             "still_window_s", "still_max_gyro_rad_s", "still_max_accel_deviation_m_s2", "rest_max_gyro_rad_s",
             "rest_max_accel_deviation_m_s2", "zero_velocity_std_m_s", "rest_max_speed_m_s", "fix_window_s",
             "fix_interval_s", "fix_inlier_threshold_m", "fix_min_position_std_m", "lockout_median_nis",
             "recovery_std_m", "tdoa_std_override_m")
_FRACTIONS = ("fix_min_inlier_fraction", "lockout_rejection_fraction")  # in (0, 1]
_MINIMUM = {"fix_min_pairs": 3, "lockout_window": 5}
_PAIR_LISTS = ("nominal_pairs", "tdoa_std_override_pairs")


def _validate(config: EskfConfig) -> None:
    """Raise a ConfigurationError naming the first bad parameter and what it must be."""
    for f in dataclasses.fields(config):
        _check_type(f.name, getattr(config, f.name), f.default)
    for name in _POSITIVE:
        values = getattr(config, name)
        if any(value <= 0 for value in (values if isinstance(values, tuple) else (values,))):
            raise ConfigurationError(f"'{name}' must be > 0, got {values!r}")
    for name in _FRACTIONS:
        if not 0 < getattr(config, name) <= 1:
            raise ConfigurationError(f"'{name}' must be in (0, 1], got {getattr(config, name)!r}")
    for name, minimum in _MINIMUM.items():
        if getattr(config, name) < minimum:
            raise ConfigurationError(f"'{name}' must be ≥ {minimum}, got {getattr(config, name)!r}")
    if len(config.lever_arm_m) != 3:
        raise ConfigurationError(f"'lever_arm_m' must be 3 numbers [x, y, z] (m), got {config.lever_arm_m!r}")
    if config.workspace_margin_m < 0:
        raise ConfigurationError(f"'workspace_margin_m' must be ≥ 0, got {config.workspace_margin_m!r}")
    if not 0 <= config.covariance_period_s <= 0.05:
        raise ConfigurationError(f"'covariance_period_s' must be in [0, 0.05], got {config.covariance_period_s!r}")
    if config.imu_max_gap_s <= config.imu_gap_s:
        raise ConfigurationError("'imu_max_gap_s' must exceed 'imu_gap_s'")
    for name in _PAIR_LISTS:
        flat = getattr(config, name)
        if len(flat) % 2:
            raise ConfigurationError(f"'{name}' must list anchor pairs flat [a, b, ...]: odd length {len(flat)}")
    n_pairs = len(config.tdoa_std_override_pairs) // 2
    if len(config.tdoa_std_override_m) != n_pairs:
        raise ConfigurationError(
            f"'tdoa_std_override_m' has {len(config.tdoa_std_override_m)} values for {n_pairs} pairs")


def _check_type(name: str, value: object, default: object) -> None:
    """The value has the default's type: a bool, an int, a finite number, or a list of
    finite numbers (anchor ids 0..255 in the pair lists)."""
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigurationError(f"'{name}' must be true or false, got {value!r}")
    elif isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigurationError(f"'{name}' must be an integer, got {value!r}")
    elif isinstance(default, float):
        if not _is_finite_number(value):
            raise ConfigurationError(f"'{name}' must be a finite number, got {value!r}")
    elif name in _PAIR_LISTS:
        if not isinstance(value, tuple) or not all(_is_anchor_id(item) for item in value):
            raise ConfigurationError(f"'{name}' must be a flat list of anchor ids 0..{MAX_ANCHOR_ID}, got {value!r}")
    elif not isinstance(value, tuple) or not all(_is_finite_number(item) for item in value):
        raise ConfigurationError(f"'{name}' must be a list of finite numbers, got {value!r}")


def _is_finite_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _is_anchor_id(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= MAX_ANCHOR_ID
