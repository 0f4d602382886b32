"""DiagnosticsWatch over real DDS: a node's counters as its /diagnostics reports them."""

from __future__ import annotations

import threading
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.signals import SignalHandlerOptions

from uwb_evaluation.core.node_counters import COUNTER_KEYS
from uwb_evaluation.ros.diagnostics_watch import DIAGNOSTICS_TOPIC, DiagnosticsWatch

NODE = "/agent_0/eskf_node"
REPORT_PERIOD_S = 0.2


class ReportingNode:
    """Publishes NODE's counters every REPORT_PERIOD_S: `imu` as `imu_counts` gives them, then the last forever."""

    def __init__(self, imu_counts: list[int]) -> None:
        self._counts = imu_counts
        self._stop = threading.Event()

    def __enter__(self) -> ReportingNode:
        self._context = rclpy.Context()
        rclpy.init(args=[], context=self._context, signal_handler_options=SignalHandlerOptions.NO)
        self._node = rclpy.create_node("reporter", context=self._context, start_parameter_services=False)
        self._publisher = self._node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self._thread = threading.Thread(target=self._report, daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *_) -> None:
        self._stop.set()
        self._thread.join()
        self._node.destroy_node()
        rclpy.try_shutdown(context=self._context)

    def _report(self) -> None:
        index = 0
        while not self._stop.wait(REPORT_PERIOD_S):
            imu = self._counts[min(index, len(self._counts) - 1)]
            index += 1
            by_report: dict[str, list[KeyValue]] = {}
            for name, (report, key) in COUNTER_KEYS.items():
                value = imu if name == "imu" else index  # every other counter keeps changing
                by_report.setdefault(report, []).append(KeyValue(key=key, value=str(value)))
            self._publisher.publish(DiagnosticArray(status=[DiagnosticStatus(name=f"{NODE}: {report}", values=values)
                                                            for report, values in by_report.items()]))


@pytest.mark.timeout(60)
def test_settled_once_two_reports_in_a_row_agree_on_the_named_counters():
    with DiagnosticsWatch(NODE, "agent_0") as watch, ReportingNode([10, 20, 30, 35]):
        counters = watch.wait_until_settled(("imu",), timeout_s=20.0, cancelled=threading.Event())
    assert counters is not None
    assert counters["imu"] == 35  # not an earlier count: those changed from one report to the next


@pytest.mark.timeout(60)
def test_a_node_still_counting_never_settles_within_the_timeout():
    with DiagnosticsWatch(NODE, "agent_0") as watch, ReportingNode(list(range(0, 10_000, 7))):
        started_s = time.monotonic()
        counters = watch.wait_until_settled(("imu",), timeout_s=2.0, cancelled=threading.Event())
    assert counters is None
    assert time.monotonic() - started_s == pytest.approx(2.0, abs=0.5)


@pytest.mark.timeout(60)
def test_a_cancelled_wait_returns_none_at_once():
    cancelled = threading.Event()
    cancelled.set()
    with DiagnosticsWatch(NODE, "agent_0") as watch, ReportingNode([5]):
        assert watch.wait_until_settled(("imu",), timeout_s=20.0, cancelled=cancelled) is None
