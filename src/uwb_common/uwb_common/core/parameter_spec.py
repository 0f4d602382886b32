"""What a node parameter is, without ROS: name, default, description, range, validator.

`uwb_common.ros.parameters.declare_parameters` turns specs into declared parameters with
descriptors; keeping the specs ROS-free lets tools that share a params file with a node
(e.g. `replay` and `eskf_node`) know the node's parameters without importing rclpy.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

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
    # The element type (int or float) of a list parameter: ROS cannot tell an empty integer
    # array from an empty double array.
    element_type: type | None = None

    def check(self, value: Any) -> str | None:
        """None when `value` is acceptable, else the reason."""
        return None if self.validator is None else self.validator(value)


def not_empty(reason: str = "must not be empty") -> Validator:
    """A string parameter that must hold more than white space; `reason` says what it names."""
    return lambda value: None if value.strip() else reason


def one_of(choices, show: Callable[[Any], str] = str) -> Validator:
    """A parameter that takes one of `choices` (in their order), each written by `show`."""
    choices = tuple(choices)
    listed = ", ".join(show(choice) for choice in choices)
    return lambda value: None if value in choices else f"choose one of {listed}"
