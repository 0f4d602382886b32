"""Params files: the sections that apply to a node, as rcl reads them."""

import pytest

from uwb_common.core.errors import ConfigurationError
from uwb_common.core.yaml_files import node_section_key, read_node_parameters


def write(tmp_path, text):
    path = tmp_path / "params.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("key", ["eskf_node", "/eskf_node", "/**/eskf_node", "/**"])
def test_a_section_for_the_node_in_any_of_rcls_spellings_applies(tmp_path, key):
    path = write(tmp_path, f"{key}:\n  ros__parameters:\n    rate: 2.0\n")
    assert read_node_parameters(path, "eskf_node") == {"rate": 2.0}


def test_sections_of_other_nodes_do_not_apply(tmp_path):
    path = write(tmp_path, "/**/eskf_node:\n  ros__parameters: {rate: 2.0}\n"
                           "/**/other:\n  ros__parameters: {rate: 9.0}\n")
    assert read_node_parameters(path, "eskf_node") == {"rate": 2.0}


def test_matching_sections_merge_in_file_order(tmp_path):
    path = write(tmp_path, "/**:\n  ros__parameters: {rate: 1.0, depth: 3}\n"
                           "/**/eskf_node:\n  ros__parameters: {rate: 2.0}\n")
    assert read_node_parameters(path, "eskf_node") == {"rate": 2.0, "depth": 3}


def test_a_file_without_a_section_for_the_node_names_the_expected_key(tmp_path):
    path = write(tmp_path, "other_node:\n  ros__parameters: {}\n")
    with pytest.raises(ConfigurationError, match=r"no section for node 'eskf_node'.*/\*\*/eskf_node"):
        read_node_parameters(path, "eskf_node")


def test_the_project_writes_sections_that_apply_in_any_namespace():
    assert node_section_key("lps_driver_node") == "/**/lps_driver_node"
