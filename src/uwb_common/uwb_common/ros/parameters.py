"""Declare parameters with descriptors and ranges, and validate them with a reason.

Every node describes its parameters as `ParameterSpec`s. Declaration attaches a
ParameterDescriptor (description, range, read-only) so rclpy enforces ranges itself, then
runs each spec's validator on the start-up value and on every later change; a refused
change is answered with the validator's reason, a bad start-up value raises
ConfigurationError naming the parameter.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from uwb_common.core.errors import ConfigurationError

# Returns None when the value is acceptable, otherwise the reason it is not.
Validator = Callable[[Any], "str | None"]


@dataclass(frozen=True)
class ParameterSpec:
    name: str
    default: Any
    description: str
    float_range: tuple[float, float] | None = None
    integer_range: tuple[int, int] | None = None
    validator: Validator | None = None
    read_only: bool = False

    def descriptor(self) -> ParameterDescriptor:
        descriptor = ParameterDescriptor(description=self.description, read_only=self.read_only)
        if self.float_range is not None:
            low, high = self.float_range
            descriptor.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high))]
        if self.integer_range is not None:
            low, high = self.integer_range
            descriptor.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
        return descriptor


def declare_parameters(node: Node, specs: Iterable[ParameterSpec]) -> dict[str, Any]:
    """Declare `specs` on `node`, validate their values, and guard later changes.

    Returns the validated start-up values by name.
    """
    by_name = {spec.name: spec for spec in specs}
    values: dict[str, Any] = {}
    for spec in by_name.values():
        try:
            parameter = node.declare_parameter(spec.name, spec.default, spec.descriptor())
        except (InvalidParameterTypeException, InvalidParameterValueException) as error:
            raise ConfigurationError(f"parameter '{spec.name}': {error}") from None
        reason = _check(spec, parameter.value)
        if reason is not None:
            raise ConfigurationError(f"parameter '{spec.name}' = {parameter.value!r}: {reason}")
        values[spec.name] = parameter.value

    def on_set(parameters: list[Parameter]) -> SetParametersResult:
        for parameter in parameters:
            spec = by_name.get(parameter.name)
            reason = None if spec is None else _check(spec, parameter.value)
            if reason is not None:
                return SetParametersResult(successful=False, reason=f"{parameter.name}: {reason}")
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    return values


def _check(spec: ParameterSpec, value: Any) -> str | None:
    return None if spec.validator is None else spec.validator(value)
