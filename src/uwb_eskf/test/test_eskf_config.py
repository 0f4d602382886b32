"""The parameter set: validated, read from the ROS params file the node will share."""

import math
import pathlib

import pytest

from uwb_common.core.errors import ConfigurationError
from uwb_common.core.yaml_files import read_node_parameters
from uwb_common.ros.paths import resolve_path
from uwb_eskf.core.config import EskfConfig
from uwb_eskf.node_settings import SHELL_PARAMETER_NAMES
from uwb_eskf.offline import INSTALLED_PARAMS, load_config


def test_shipped_params_file_sets_every_estimator_parameter_it_lists(config_dir):
    parameters = read_node_parameters(config_dir / "eskf.yaml", "eskf_node")
    config = load_config(config_dir / "eskf.yaml")
    estimator_parameters = {name: value for name, value in parameters.items() if name not in SHELL_PARAMETER_NAMES}
    assert {name: getattr(config, name) for name in estimator_parameters} == {
        name: tuple(value) if isinstance(value, list) else value for name, value in estimator_parameters.items()}


def test_config_round_trips_through_its_parameters():
    config = EskfConfig(nominal_pairs=(0, 1, 1, 2), lever_arm_m=(0.0, 0.0, 0.1), fix_min_pairs=7)
    assert EskfConfig.from_parameters(config.to_parameters()) == config


def test_unknown_parameter_is_named_with_the_known_ones():
    with pytest.raises(ConfigurationError, match=r"unknown parameter\(s\) \['tdoa_sdt_m'\]"):
        EskfConfig.from_parameters({"tdoa_sdt_m": 0.1})


@pytest.mark.parametrize("name", ["tdoa_std_m", "tdoa_rejection_threshold", "accel_noise_density"])
def test_non_positive_values_are_refused_by_name(name):
    with pytest.raises(ConfigurationError, match=f"'{name}' must be > 0"):
        EskfConfig.from_parameters({name: 0.0})


@pytest.mark.parametrize(("name", "value", "reason"), [
    ("workspace_margin_m", math.nan, "a finite number"),
    ("initial_yaw_rad", math.inf, "a finite number"),
    ("tdoa_std_m", "0.1", "a finite number"),
    ("fix_min_pairs", 6.5, "an integer"),
    ("zero_velocity_updates", "yes", "true or false"),
    ("lever_arm_m", "abc", "a list of finite numbers"),
    ("nominal_pairs", [0, 1.5], "a flat list of anchor ids"),
])
def test_values_of_the_wrong_type_are_refused_by_name(name, value, reason):
    with pytest.raises(ConfigurationError, match=f"'{name}' must be {reason}"):
        EskfConfig.from_parameters({name: value})


def test_pair_overrides_need_one_std_per_pair():
    with pytest.raises(ConfigurationError, match="2 values for 1 pairs"):
        EskfConfig.from_parameters({"tdoa_std_override_pairs": [0, 1], "tdoa_std_override_m": [0.1, 0.2]})


def test_flat_pair_lists_must_have_even_length():
    with pytest.raises(ConfigurationError, match="odd length 3"):
        EskfConfig.from_parameters({"nominal_pairs": [0, 1, 2]})


def test_params_file_without_the_node_key_is_refused(tmp_path: pathlib.Path):
    path = tmp_path / "p.yaml"
    path.write_text("other_node:\n  ros__parameters: {}\n")
    with pytest.raises(ConfigurationError, match="eskf_node: ros__parameters"):
        load_config(path)


def test_missing_params_file_is_named(tmp_path: pathlib.Path):
    with pytest.raises(ConfigurationError, match="cannot read parameters"):
        load_config(tmp_path / "absent.yaml")


def test_replay_defaults_to_the_installed_copy_of_the_workspace_params(config_dir):
    assert resolve_path(INSTALLED_PARAMS).read_text() == (config_dir / "eskf.yaml").read_text()
