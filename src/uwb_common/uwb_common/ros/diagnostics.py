"""StatusReports as diagnostic_msgs/DiagnosticArray (diagnostic_updater is not on PyPI)."""

from __future__ import annotations

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Header

from uwb_common.core.status import StatusReport


def to_diagnostic_status(report: StatusReport, hardware_id: str) -> DiagnosticStatus:
    return DiagnosticStatus(level=bytes([report.level]), name=report.name, message=report.message,
                            hardware_id=hardware_id,
                            values=[KeyValue(key=key, value=value) for key, value in report.values.items()])


def to_diagnostic_array(reports: list[StatusReport], hardware_id: str, stamp: Time) -> DiagnosticArray:
    return DiagnosticArray(header=Header(stamp=stamp),
                           status=[to_diagnostic_status(report, hardware_id) for report in reports])
