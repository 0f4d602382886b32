"""The parameter set: validated, read from the ROS params file the node will share."""

import pathlib

import pytest

from uwb_common.core.errors import ConfigurationError
from uwb_eskf.core.config import EskfConfig
from uwb_eskf.replay import installed_params_file, load_config


def test_shipped_params_file_loads(config_dir):
    config = load_config(config_dir / "eskf.yaml")
    assert config.tdoa_std_m > 0 and config.tdoa_rejection_threshold > 0


def test_unknown_parameter_is_named_with_the_known_ones():
    with pytest.raises(ConfigurationError, match=r"unknown parameter\(s\) \['tdoa_sdt_m'\]"):
        EskfConfig.from_parameters({"tdoa_sdt_m": 0.1})


@pytest.mark.parametrize("name", ["tdoa_std_m", "tdoa_rejection_threshold", "accel_noise_density"])
def test_non_positive_values_are_refused_by_name(name):
    with pytest.raises(ConfigurationError, match=name):
        EskfConfig.from_parameters({name: 0.0})


def test_pair_overrides_need_one_std_per_pair():
    with pytest.raises(ConfigurationError, match="2 values for 1 pairs"):
        EskfConfig.from_parameters({"tdoa_std_override_pairs": [0, 1], "tdoa_std_override_m": [0.1, 0.2]})


def test_flat_pair_lists_must_have_even_length():
    with pytest.raises(ConfigurationError, match="odd length 3"):
        EskfConfig.from_parameters({"nominal_pairs": [0, 1, 2]}).noise_model()


def test_params_file_without_the_node_key_is_refused(tmp_path: pathlib.Path):
    path = tmp_path / "p.yaml"
    path.write_text("other_node:\n  ros__parameters: {}\n")
    with pytest.raises(ConfigurationError, match="eskf_node: ros__parameters"):
        load_config(path)


def test_missing_params_file_is_named(tmp_path: pathlib.Path):
    with pytest.raises(ConfigurationError, match="cannot read parameters"):
        load_config(tmp_path / "absent.yaml")


def test_replay_defaults_to_the_installed_copy_of_the_workspace_params(config_dir):
    assert installed_params_file().read_text() == (config_dir / "eskf.yaml").read_text()
