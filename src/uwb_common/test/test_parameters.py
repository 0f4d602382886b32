"""Parameters declared with descriptors: ranges enforced, validators give reasons."""

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter

from uwb_common.core.errors import ConfigurationError
from uwb_common.core.parameter_spec import ParameterSpec
from uwb_common.ros.parameters import declare_parameters

SPECS = (
    ParameterSpec("rate_hz", 100.0, "Output rate (Hz).", float_range=(1.0, 1000.0)),
    ParameterSpec("depth", 10, "Queue depth.", integer_range=(1, 100)),
    ParameterSpec("frame_id", "map", "Frame.", validator=lambda value: None if value else "must not be empty"),
)


@pytest.fixture
def make_node():
    context = Context()
    rclpy.init(context=context)
    nodes = []

    def make(overrides=()):
        node = Node("parameter_test", context=context, parameter_overrides=list(overrides))
        nodes.append(node)
        return node

    yield make
    for node in nodes:
        node.destroy_node()
    rclpy.try_shutdown(context=context)


def test_declared_values_are_returned_with_descriptions(make_node):
    node = make_node()
    values = declare_parameters(node, SPECS)
    assert values == {"rate_hz": 100.0, "depth": 10, "frame_id": "map"}
    assert node.describe_parameter("rate_hz").description == "Output rate (Hz)."


def test_out_of_range_change_is_refused(make_node):
    node = make_node()
    declare_parameters(node, SPECS)
    result = node.set_parameters([Parameter("rate_hz", value=5000.0)])[0]
    assert not result.successful
    assert node.get_parameter("rate_hz").value == 100.0


def test_validator_refusal_carries_its_reason(make_node):
    node = make_node()
    declare_parameters(node, SPECS)
    result = node.set_parameters([Parameter("frame_id", value="")])[0]
    assert not result.successful
    assert result.reason == "frame_id: must not be empty"


def test_valid_change_is_accepted(make_node):
    node = make_node()
    declare_parameters(node, SPECS)
    assert node.set_parameters([Parameter("depth", value=20)])[0].successful


def test_bad_start_up_value_raises_configuration_error_naming_parameter(make_node):
    node = make_node([Parameter("frame_id", value="")])
    with pytest.raises(ConfigurationError, match="parameter 'frame_id' = '': must not be empty"):
        declare_parameters(node, SPECS)


def test_out_of_range_start_up_value_raises_configuration_error(make_node):
    node = make_node([Parameter("depth", value=0)])
    with pytest.raises(ConfigurationError, match="parameter 'depth'"):
        declare_parameters(node, SPECS)


def test_start_up_value_of_the_wrong_type_raises_configuration_error(make_node):
    node = make_node([Parameter("rate_hz", value=476)])  # an integer where a float is declared
    with pytest.raises(ConfigurationError, match="parameter 'rate_hz'"):
        declare_parameters(node, SPECS)


def test_params_file_entry_no_spec_declares_is_refused_by_name(make_node):
    node = make_node([Parameter("baud_rate", value=115200)])
    with pytest.raises(ConfigurationError, match=r"unknown parameter.*baud_rate.*it has: depth, frame_id, rate_hz"):
        declare_parameters(node, SPECS)


def test_qos_overrides_are_not_unknown_parameters(make_node):
    node = make_node([Parameter("qos_overrides./odometry.publisher.depth", value=100)])
    assert declare_parameters(node, SPECS)["depth"] == 10


@pytest.mark.parametrize(("element_type", "value"), [(int, [0, 1, 2, 3]), (float, [0.5, 1.5])])
def test_list_parameter_with_an_empty_default_takes_a_list_of_its_element_type(make_node, element_type, value):
    spec = ParameterSpec("pairs", (), "Pairs.", element_type=element_type)
    assert list(declare_parameters(make_node([Parameter("pairs", value=value)]), [spec])["pairs"]) == value


def test_list_parameter_with_an_empty_default_left_unset_is_the_default(make_node):
    spec = ParameterSpec("pairs", (), "Pairs.", element_type=int)
    assert declare_parameters(make_node(), [spec])["pairs"] == ()
