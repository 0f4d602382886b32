"""Health as plain status reports: what a node's /diagnostics says, without ROS."""

from __future__ import annotations

from dataclasses import dataclass, field

OK, WARN, ERROR = 0, 1, 2  # the levels of diagnostic_msgs/DiagnosticStatus


@dataclass(frozen=True)
class StatusReport:
    name: str
    level: int
    message: str  # a sentence a person reads
    values: dict[str, str] = field(default_factory=dict)
