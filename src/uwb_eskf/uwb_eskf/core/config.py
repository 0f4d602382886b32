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

from uwb_common.core.anchors import MAX_ANCHOR_ID
from uwb_common.core.errors import ConfigurationError
from uwb_common.core.imu import ImuNoise
from uwb_eskf.core.eskf import Rectification
from uwb_eskf.core.noise import TdoaNoiseModel
from uwb_eskf.core.still import RestLimits

PARAMS_FILE_NODE = "eskf_node"
MAX_ORDERED_PAIRS = (MAX_ANCHOR_ID + 1) * MAX_ANCHOR_ID


def _parameter(default, description: str, low=None, high=None, *, above_low: bool = False,
               anchor_pairs: bool = False):
    """A field with its description (units included) and its range [low, high] (or (low,
    high] with `above_low`), for the node's parameter descriptors and for validation;
    `anchor_pairs`: a flat list of anchor ids [a0, b0, a1, b1, ...]."""
    return field(default=default, metadata={"description": description, "low": low, "high": high,
                                            "above_low": above_low, "anchor_pairs": anchor_pairs})


_POSITIVE = {"low": 0.0, "above_low": True}


@dataclass(frozen=True)
class EskfConfig:
    lever_arm_m: tuple[float, float, float] = _parameter(
        (-0.01245, 0.00127, 0.0908), "IMU → UWB antenna [x, y, z] in the body frame (m); UTIL devkit value.")
    accel_noise_density: float = _parameter(0.02, "Accelerometer white noise density (m/s²/√Hz).", high=100.0,
                                            **_POSITIVE)
    gyro_noise_density: float = _parameter(0.002, "Gyroscope white noise density (rad/s/√Hz).", high=100.0,
                                           **_POSITIVE)
    accel_bias_random_walk: float = _parameter(0.005, "Accelerometer bias random walk (m/s³/√Hz).", high=100.0,
                                               **_POSITIVE)
    accel_rectification_std: float = _parameter(
        0.0, "Prior std of the accelerometer's vibration rectification coefficients (m/s² of offset per m/s² "
        "of the vibration std measured on each IMU block, per body axis; 0: no rectification states): the "
        "offset read is b_a + k ⊙ vibration, k learnt in flight.", 0.0, 100.0)
    accel_rectification_random_walk: float = _parameter(
        0.0, "Random walk of the rectification coefficients (1/√s).", 0.0, 100.0)
    gyro_bias_random_walk: float = _parameter(0.0002, "Gyroscope bias random walk (rad/s²/√Hz).", high=100.0,
                                              **_POSITIVE)
    covariance_period_s: float = _parameter(
        0.0, "Propagate the covariance at most this often (s; 0: every IMU sample); the nominal state follows "
        "every sample.", 0.0, 0.05)
    tdoa_std_m: float = _parameter(0.1, "TDOA standard deviation when no other rule applies (m).", high=10.0,
                                   **_POSITIVE)
    nominal_pairs: tuple[int, ...] = _parameter(
        (), "Nominal pair set Γ, flat [a0, b0, a1, b1, ...]; pairs outside it get outside_nominal_variance_m2.",
        anchor_pairs=True)
    outside_nominal_variance_m2: float = _parameter(0.025, "TDOA variance of pairs outside nominal_pairs (m²).",
                                                    high=100.0, **_POSITIVE)
    tdoa_std_override_pairs: tuple[int, ...] = _parameter(
        (), "Pairs with their own TDOA std, flat [a0, b0, ...]; one tdoa_std_override_m per pair.",
        anchor_pairs=True)
    tdoa_std_override_m: tuple[float, ...] = _parameter((), "TDOA std of each tdoa_std_override_pairs pair (m).",
                                                        high=10.0, **_POSITIVE)
    tdoa_rejection_threshold: float = _parameter(
        3.0, "Mahalanobis distance |r|/√S above which a TDOA is rejected (compared as r²/S > threshold²).",
        high=1000.0, **_POSITIVE)
    tdoa_full_weight_threshold: float = _parameter(
        3.0, "Mahalanobis distance up to which a TDOA is fused at full weight; beyond it the weight falls as "
        "(threshold/distance)² (robust, Cauchy-like) until tdoa_rejection_threshold.", high=1000.0, **_POSITIVE)
    # Per-anchor NLOS range biases (Gauss–Markov states): a TDOA carries β_b − β_a.
    anchor_bias_std_m: float = _parameter(
        0.0, "Stationary std of each anchor's range bias (m); 0: no bias states.", 0.0, 10.0)
    anchor_bias_time_constant_s: float = _parameter(
        1.0, "Correlation time of the anchor range biases (s).", high=1000.0, **_POSITIVE)
    tdoa_max_lag_s: float = _parameter(
        0.05, "A TDOA stamped more than this before (or after) the newest IMU sample is not fused (s).", high=1.0,
        **_POSITIVE)
    history_length_s: float = _parameter(
        1.0, "IMU and TDOA delivered up to this far apart (s) are processed in stamp order: a TDOA that arrives "
        "after the IMU moved on is fused at its stamp and the IMU after it propagated again, so the estimate is "
        "the replay's whatever the machine's load (the odometry is forecast meanwhile, or waits: "
        "wait_for_stamp_order); 0: arrival order.", 0.0, 60.0)
    imu_gap_s: float = _parameter(0.01, "Longer IMU intervals are counted as gaps, still propagated (s).",
                                  high=10.0, **_POSITIVE)
    imu_max_gap_s: float = _parameter(
        0.5, "Longer IMU intervals, either way, are time jumps: the position is initialised again (s).", high=60.0,
        **_POSITIVE)
    reset_on_time_jump_back: bool = _parameter(
        False, "On an IMU time jump back (a looped bag, a reset clock) reset the whole estimator, not just the "
        "position. A jump forward is an outage (samples lost): the attitude and biases are kept either way, since "
        "levelling again needs the IMU still, which a moving vehicle never is.")

    # Self-initialisation.
    initial_yaw_rad: float = _parameter(0.0, "Yaw the filter starts with (rad).", -2 * math.pi, 2 * math.pi)
    initial_yaw_std_rad: float = _parameter(0.2, "Its standard deviation (rad).", high=10.0, **_POSITIVE)
    initial_roll_pitch_std_rad: float = _parameter(0.05, "Roll/pitch std after levelling (rad).", high=10.0,
                                                   **_POSITIVE)
    initial_velocity_std_m_s: float = _parameter(0.5, "Velocity std at start and after a fix (m/s).", high=100.0,
                                                 **_POSITIVE)
    initial_accel_bias_std_m_s2: float = _parameter(0.2, "Initial accelerometer bias std (m/s²).", high=100.0,
                                                    **_POSITIVE)
    initial_gyro_bias_std_rad_s: float = _parameter(0.01, "Initial gyro bias std (rad/s).", high=10.0, **_POSITIVE)
    still_window_s: float = _parameter(0.2, "IMU block judged level or at rest (s); cut in four parts to judge rest.",
                                       high=10.0, **_POSITIVE)
    # Levelling needs a quasi-static block: means only, whatever the vibration (core/still.py).
    still_max_gyro_rad_s: float = _parameter(0.1, "Levelling: largest mean rate of a block (rad/s).",
                                             high=10.0, **_POSITIVE)
    still_max_accel_deviation_m_s2: float = _parameter(
        0.5, "Levelling: largest deviation of a block's mean specific force magnitude from gravity (m/s²).",
        high=10.0, **_POSITIVE)
    # At rest (zero-velocity updates, the gyro bias): quasi-static, and the block's low-passed
    # signals constant to within the noise measured on it (core/still.py); met on the ground
    # with the motors off and by no block of the UTIL flights in the air.
    zero_velocity_updates: bool = _parameter(True, "Zero-velocity updates after every at-rest IMU block.")
    rest_max_gyro_rad_s: float = _parameter(0.05, "At rest: largest mean rate (rad/s, the gyro bias included).",
                                            high=10.0, **_POSITIVE)
    rest_max_accel_deviation_m_s2: float = _parameter(
        0.5, "At rest: largest deviation of the mean specific force magnitude from gravity (m/s²).", high=10.0,
        **_POSITIVE)
    rest_accel_wander_floor_m_s2: float = _parameter(
        0.1, "At rest the block's four part means of the specific force may differ by this std (m/s²) even when "
        "its measured noise is smaller.", high=10.0, **_POSITIVE)
    rest_gyro_wander_floor_rad_s: float = _parameter(
        0.005, "At rest the block's four part means of the rate may differ by this std (rad/s) even when its "
        "measured noise is smaller.", high=1.0, **_POSITIVE)
    zero_velocity_std_m_s: float = _parameter(0.02, "Std of the zero-velocity pseudo-measurement (m/s).",
                                              high=10.0, **_POSITIVE)
    rest_max_speed_m_s: float = _parameter(
        0.3, "No zero-velocity update while the estimate moves faster (m/s): an IMU cannot tell rest from motion "
        "at constant velocity (a wheeled robot on a smooth floor).", high=100.0, **_POSITIVE)
    fix_window_s: float = _parameter(0.3, "TDOA of the last this long make a multilateration fix (s).", high=10.0,
                                     **_POSITIVE)
    fix_interval_s: float = _parameter(0.1, "At most one fix attempt this often (s).", high=10.0, **_POSITIVE)
    fix_inlier_threshold_m: float = _parameter(0.3, "A TDOA with a fix residual up to this is an inlier (m).",
                                               high=10.0, **_POSITIVE)
    fix_min_inlier_fraction: float = _parameter(0.8, "A fix must explain at least this share of its window.",
                                                high=1.0, **_POSITIVE)
    fix_min_inlier_fraction_at_rest: float = _parameter(
        0.6, "A vehicle at rest may start from a fix that explains this share, when a fix of an earlier window "
        "at rest (not overlapping) agrees with it: NLOS-heavy places (the end of a hallway) keep a quarter of a "
        "still handheld's TDOA biased beyond fix_inlier_threshold_m.", high=1.0, **_POSITIVE)
    fix_min_pairs: int = _parameter(6, "A fix needs this many distinct anchor pairs among its inliers.", 3,
                                    MAX_ORDERED_PAIRS)
    fix_min_position_std_m: float = _parameter(0.1, "Floor added to a fix's position std (m).", high=100.0,
                                               **_POSITIVE)
    workspace_margin_m: float = _parameter(0.5, "Fixes are bounded to the anchors' box grown by this (m).", 0.0,
                                           100.0)

    # Lock-out: blocks of TDOA updates that look wrong make the estimator check the state
    # against a fix; it is re-initialised only when a fix explains the data and disagrees.
    lockout_window: int = _parameter(40, "TDOA updates per judged block.", 5, 10_000)
    lockout_rejection_fraction: float = _parameter(0.6, "A block with this share rejected is suspect.",
                                                   high=1.0, **_POSITIVE)
    lockout_median_nis: float = _parameter(3.0, "A block with a larger median NIS is suspect (χ²(1) median "
                                           "0.455).", high=1e6, **_POSITIVE)
    fix_disagreement_threshold: float = _parameter(
        4.0, "A passing fix this many std (Mahalanobis, fix and state covariance) from the state proves the state "
        "wrong: the position is re-initialised from it.", high=1000.0, **_POSITIVE)
    max_unfused_s: float = _parameter(
        0.5, "Tracking this long without a fused TDOA while TDOA from 4 or more pairs arrive: re-initialise from a "
        "fix, or widen the covariance when none passes (s).", high=60.0, **_POSITIVE)
    recovery_std_m: float = _parameter(
        1.0, "Without a usable fix, position (m) and velocity (m/s) std are widened to at least this.", high=100.0,
        **_POSITIVE)
    recovery_accel_bias_std_m_s2: float = _parameter(
        2.0, "When a state that drifts away from the TDOA is re-initialised, the accelerometer bias std is widened "
        "to at least this (m/s²): the 2021-04-25 Crazyflie's offsets reach 3.4 m/s², an LSM9DS1's datasheet "
        "zero-g offset 0.9 m/s².", high=1000.0, **_POSITIVE)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if isinstance(f.default, tuple) and isinstance(getattr(self, f.name), list):
                object.__setattr__(self, f.name, tuple(getattr(self, f.name)))  # YAML gives lists
        _validate(self)

    @classmethod
    def from_parameters(cls, parameters: Mapping[str, object], source: str = "parameters",
                        other_names: frozenset[str] = frozenset()) -> EskfConfig:
        """The config of a `ros__parameters` mapping; errors start with `source` (the file).
        `other_names` are parameters of the same file meant for the node shell, not this."""
        if not isinstance(parameters, Mapping):
            raise ConfigurationError(f"{source}: expected a mapping of parameter names to values")
        known = sorted(f.name for f in dataclasses.fields(cls))
        unknown = sorted(set(parameters) - set(known) - other_names)
        if unknown:
            everything = sorted([*known, *other_names])
            raise ConfigurationError(f"{source}: unknown parameter(s) {unknown}; known: {everything}")
        try:
            return cls(**{name: value for name, value in parameters.items() if name in known})
        except ConfigurationError as error:
            raise ConfigurationError(f"{source}: {error}") from None

    def to_parameters(self) -> dict[str, object]:
        """The `ros__parameters` mapping that `from_parameters` reads back as this config."""
        return {f.name: list(value) if isinstance(value := getattr(self, f.name), tuple) else value
                for f in dataclasses.fields(self)}

    def rest_limits(self) -> RestLimits:
        return RestLimits(self.rest_max_gyro_rad_s, self.rest_max_accel_deviation_m_s2,
                          self.rest_accel_wander_floor_m_s2, self.rest_gyro_wander_floor_rad_s)

    def imu_noise(self) -> ImuNoise:
        return ImuNoise(self.accel_noise_density, self.gyro_noise_density,
                        self.accel_bias_random_walk, self.gyro_bias_random_walk)

    def rectification(self) -> Rectification | None:
        """The vibration rectification states' prior, None without them."""
        if self.accel_rectification_std <= 0:
            return None
        return Rectification(self.accel_rectification_std, self.accel_rectification_random_walk)

    def noise_model(self) -> TdoaNoiseModel:
        overrides = dict(zip(_pairs(self.tdoa_std_override_pairs), self.tdoa_std_override_m, strict=True))
        return TdoaNoiseModel(self.tdoa_std_m, _pairs(self.nominal_pairs), self.outside_nominal_variance_m2, overrides)


@dataclass(frozen=True)
class ParameterRule:
    """What a parameter is and which values it takes: for descriptors and validation."""

    name: str
    default: object
    description: str
    low: float | None
    high: float | None
    above_low: bool
    anchor_pairs: bool

    @property
    def element_type(self) -> type | None:
        """The type of a list parameter's items (int for anchor pairs), None for a scalar."""
        if not isinstance(self.default, tuple):
            return None
        return int if self.anchor_pairs else float

    def check(self, value: object) -> str | None:
        """None when `value` is acceptable on its own, else the reason it is not."""
        reason = _type_reason(self, value)
        if reason is not None:
            return reason
        values = value if isinstance(value, (tuple, list)) else (value,)
        if isinstance(value, bool) or self.anchor_pairs or (self.low is None and self.high is None):
            return None
        for item in values:
            if self.low is not None and (item <= self.low if self.above_low else item < self.low):
                return f"must be {'>' if self.above_low else '≥'} {self.low:g}, got {value!r}"
            if self.high is not None and item > self.high:
                return f"must be ≤ {self.high:g}, got {value!r}"
        return None


PARAMETER_RULES: dict[str, ParameterRule] = {
    f.name: ParameterRule(f.name, f.default, f.metadata["description"], f.metadata["low"], f.metadata["high"],
                          f.metadata["above_low"], f.metadata["anchor_pairs"])
    for f in dataclasses.fields(EskfConfig)}


def _pairs(flat: Sequence[int]) -> list[tuple[int, int]]:
    return [(flat[k], flat[k + 1]) for k in range(0, len(flat), 2)]


_PAIR_LISTS = tuple(rule.name for rule in PARAMETER_RULES.values() if rule.anchor_pairs)


def _validate(config: EskfConfig) -> None:
    """Raise a ConfigurationError naming the first bad parameter and what it must be."""
    for rule in PARAMETER_RULES.values():
        reason = rule.check(getattr(config, rule.name))
        if reason is not None:
            raise ConfigurationError(f"'{rule.name}' {reason}")
    if len(config.lever_arm_m) != 3:
        raise ConfigurationError(f"'lever_arm_m' must be 3 numbers [x, y, z] (m), got {config.lever_arm_m!r}")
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


def _type_reason(rule: ParameterRule, value: object) -> str | None:
    """None when the value has the default's type: a bool, an int, a finite number, or a
    list of finite numbers (anchor ids 0..255 in the pair lists); else what it must be."""
    default = rule.default
    if isinstance(default, bool):
        return None if isinstance(value, bool) else f"must be true or false, got {value!r}"
    if isinstance(default, int):
        return None if isinstance(value, int) and not isinstance(value, bool) else f"must be an integer, got {value!r}"
    if isinstance(default, float):
        return None if _is_finite_number(value) else f"must be a finite number, got {value!r}"
    if rule.anchor_pairs:
        if isinstance(value, (tuple, list)) and all(_is_anchor_id(item) for item in value):
            return None
        return f"must be a flat list of anchor ids 0..{MAX_ANCHOR_ID}, got {value!r}"
    if isinstance(value, (tuple, list)) and all(_is_finite_number(item) for item in value):
        return None
    return f"must be a list of finite numbers, got {value!r}"


def _is_finite_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _is_anchor_id(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= MAX_ANCHOR_ID
