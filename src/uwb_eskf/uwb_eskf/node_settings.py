"""Every parameter of eskf_node, ROS-free: the estimator's (EskfConfig) and the shell's.

`config/eskf.yaml` holds both under `eskf_node: ros__parameters`; `replay` reads the same
file and ignores the shell's (it has no topics, frames or rates to set).
"""

from __future__ import annotations

from dataclasses import dataclass

from uwb_common.core.imu import ACCEL_UNITS_TO_M_S2, GYRO_UNITS_TO_RAD_S
from uwb_common.core.parameter_spec import ParameterSpec, not_empty, one_of
from uwb_eskf.core.config import PARAMETER_RULES, EskfConfig, ParameterRule

SHELL_PARAMETERS = (
    ParameterSpec("anchors_file", "", "Anchor constellation YAML (a path or package://pkg/path); empty: take the "
                  "constellation from the latched `anchors` topic (anchor_publisher).", read_only=True),
    ParameterSpec("publish_rate_hz", 420.0, "Rate of `odometry` and `pose` (Hz), published from the IMU callback "
                  "whenever 1/rate has passed: at most the IMU rate.", float_range=(1.0, 5000.0), read_only=True),
    ParameterSpec("map_frame", "map", "header.frame_id of the outputs: the anchors' frame.", validator=not_empty(),
                  read_only=True),
    ParameterSpec("base_link_frame", "base_link", "child_frame_id of the outputs: the IMU's body frame.",
                  validator=not_empty(), read_only=True),
    ParameterSpec("publish_tf", False,
                  "Publish map_frame → base_link_frame on /tf (tf2_msgs/TFMessage) with every odometry.",
                  read_only=True),
    ParameterSpec("publish_innovations", True, "Publish every TDOA update on `innovations` (TdoaInnovation).",
                  read_only=True),
    ParameterSpec("imu_accel_unit", "m/s^2", "Unit of the IMU's linear_acceleration: m/s^2 (sensor_msgs) or g.",
                  validator=one_of(sorted(ACCEL_UNITS_TO_M_S2)), read_only=True),
    ParameterSpec("imu_gyro_unit", "rad/s", "Unit of the IMU's angular_velocity: rad/s (sensor_msgs) or deg/s.",
                  validator=one_of(sorted(GYRO_UNITS_TO_RAD_S)), read_only=True),
    ParameterSpec("expected_imu_rate_hz", 476.0, "IMU rate /diagnostics expects (Hz); under 80% of it warns.",
                  float_range=(1.0, 10000.0), read_only=True),
    ParameterSpec("expected_tdoa_rate_hz", 100.0, "TDOA rate /diagnostics expects (Hz); under 80% of it warns.",
                  float_range=(1.0, 10000.0), read_only=True),
    ParameterSpec("sensor_timeout", 2.0, "An input unheard this long is reported stale (s), as robot_localization's "
                  "sensor_timeout.", float_range=(0.01, 3600.0), read_only=True),
    ParameterSpec("wait_for_stamp_order", False, "false: odometry at every IMU sample as it arrives, carried over "
                  "the IMU held for a lagging TDOA stream (history_length_s); true: odometry once the TDOA stream has "
                  "passed its stamp, the replay's outputs exactly but late by the TDOA's lag (for evaluation).",
                  read_only=True),
    ParameterSpec("max_output_lag_s", 0.25, "Odometry stamped more than this behind the wall clock (s) means the node "
                  "is behind real time: it is thinned to behind_output_rate_hz, newest first, and /diagnostics warns.",
                  float_range=(0.001, 10.0), read_only=True),
    ParameterSpec("behind_output_rate_hz", 10.0, "Rate of the odometry published while behind real time (Hz).",
                  float_range=(0.1, 1000.0), read_only=True),
    ParameterSpec("diagnostics_period_s", 1.0, "Period of /diagnostics (s).", float_range=(0.05, 60.0),
                  read_only=True),
)
SHELL_PARAMETER_NAMES = frozenset(spec.name for spec in SHELL_PARAMETERS)
DEFAULT_PUBLISH_RATE_HZ = next(spec.default for spec in SHELL_PARAMETERS if spec.name == "publish_rate_hz")


def _config_spec(rule: ParameterRule) -> ParameterSpec:
    """The ROS declaration of one estimator parameter: the rule's range where finite, its check."""
    float_range = integer_range = None
    if rule.low is not None and rule.high is not None and not isinstance(rule.default, bool):
        if isinstance(rule.default, int):
            integer_range = (int(rule.low), int(rule.high))
        elif isinstance(rule.default, float):
            float_range = (rule.low, rule.high)
    description = rule.description + (f" Range ({rule.low:g}, {rule.high:g}]." if rule.above_low and float_range
                                       else "")
    return ParameterSpec(rule.name, list(rule.default) if isinstance(rule.default, tuple) else rule.default,
                         description, float_range=float_range, integer_range=integer_range,
                         validator=rule.check, read_only=True, element_type=rule.element_type)


PARAMETERS = (*SHELL_PARAMETERS, *(_config_spec(rule) for rule in PARAMETER_RULES.values()))


@dataclass(frozen=True)
class NodeSettings:
    """The shell's parameters, typed."""

    anchors_file: str
    publish_rate_hz: float
    map_frame: str
    base_link_frame: str
    publish_tf: bool
    publish_innovations: bool
    accel_scale: float  # to m/s²
    gyro_scale: float  # to rad/s
    expected_imu_rate_hz: float
    expected_tdoa_rate_hz: float
    sensor_timeout_s: float
    diagnostics_period_s: float
    wait_for_stamp_order: bool
    max_output_lag_s: float
    behind_output_rate_hz: float


def settings_from(values: dict[str, object]) -> tuple[NodeSettings, EskfConfig]:
    """Declared parameter values → the shell's settings and the estimator's config
    (ConfigurationError when the estimator's parameters disagree with each other)."""
    config = EskfConfig(**{name: tuple(value) if isinstance(value, list) else value
                           for name, value in values.items() if name in PARAMETER_RULES})
    settings = NodeSettings(
        anchors_file=values["anchors_file"], publish_rate_hz=values["publish_rate_hz"],
        map_frame=values["map_frame"], base_link_frame=values["base_link_frame"], publish_tf=values["publish_tf"],
        publish_innovations=values["publish_innovations"],
        accel_scale=ACCEL_UNITS_TO_M_S2[values["imu_accel_unit"]],
        gyro_scale=GYRO_UNITS_TO_RAD_S[values["imu_gyro_unit"]],
        expected_imu_rate_hz=values["expected_imu_rate_hz"], expected_tdoa_rate_hz=values["expected_tdoa_rate_hz"],
        sensor_timeout_s=values["sensor_timeout"], diagnostics_period_s=values["diagnostics_period_s"],
        wait_for_stamp_order=values["wait_for_stamp_order"], max_output_lag_s=values["max_output_lag_s"],
        behind_output_rate_hz=values["behind_output_rate_hz"],
    )
    return settings, config
