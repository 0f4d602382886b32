"""Declare parameters with descriptors and ranges, and validate them with a reason.

Every node describes its parameters as `ParameterSpec`s (uwb_common.core.parameter_spec).
Declaration attaches a ParameterDescriptor (description, range, read-only) so rclpy enforces
ranges itself, then runs each spec's validator on the start-up value and on every later
change; a refused change is answered with the validator's reason, a bad start-up value or
a params-file entry no spec declares raises ConfigurationError naming the parameter.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from uwb_common.core.errors import ConfigurationError
from uwb_common.core.parameter_spec import ParameterSpec

# Parameters rclpy itself declares, or that publishers declare later for QoS overrides.
_STANDARD_PARAMETERS = frozenset({"use_sim_time", "start_type_description_service"})
_QOS_OVERRIDE_PREFIX = "qos_overrides."
_EMPTY_ARRAY_TYPES = {int: Parameter.Type.INTEGER_ARRAY, float: Parameter.Type.DOUBLE_ARRAY}


def descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    result = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
    if spec.float_range is not None:
        low, high = spec.float_range
        result.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high))]
    if spec.integer_range is not None:
        low, high = spec.integer_range
        result.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
    return result


def declare_parameters(node: Node, specs: Iterable[ParameterSpec]) -> dict[str, Any]:
    """Declare `specs` on `node`, validate their values, and guard later changes.

    Returns the validated start-up values by name.
    """
    by_name = {spec.name: spec for spec in specs}
    _refuse_unknown_overrides(node, by_name)
    values: dict[str, Any] = {}
    for spec in by_name.values():
        empty_array = isinstance(spec.default, (list, tuple)) and not spec.default
        initial = _EMPTY_ARRAY_TYPES[spec.element_type] if empty_array else spec.default
        try:
            parameter = node.declare_parameter(spec.name, initial, descriptor(spec))
        except (InvalidParameterTypeException, InvalidParameterValueException) as error:
            raise ConfigurationError(f"parameter '{spec.name}': {error}") from None
        value = spec.default if parameter.value is None else parameter.value
        reason = spec.check(value)
        if reason is not None:
            raise ConfigurationError(f"parameter '{spec.name}' = {value!r}: {reason}")
        values[spec.name] = value

    def on_set(parameters: list[Parameter]) -> SetParametersResult:
        for parameter in parameters:
            spec = by_name.get(parameter.name)
            reason = None if spec is None else spec.check(parameter.value)
            if reason is not None:
                return SetParametersResult(successful=False, reason=f"{parameter.name}: {reason}")
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    return values


def _refuse_unknown_overrides(node: Node, specs: dict[str, ParameterSpec]) -> None:
    """A params file entry no spec declares is a typo or a parameter of another node: rclpy
    would ignore it silently. (rclpy offers the overrides only as `_parameter_overrides`.)"""
    unknown = sorted(name for name in node._parameter_overrides
                     if name not in specs and name not in _STANDARD_PARAMETERS
                     and not name.startswith(_QOS_OVERRIDE_PREFIX))
    if unknown:
        raise ConfigurationError(f"unknown parameter(s) {', '.join(unknown)} for node '{node.get_name()}'; "
                                 f"it has: {', '.join(sorted(specs))}")
