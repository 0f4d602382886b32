"""The node's counters read from its /diagnostics statuses, among other nodes'."""

from __future__ import annotations

from types import SimpleNamespace

from uwb_evaluation.core.node_counters import COUNTER_KEYS, counters_of, node_reports


def status(name: str, **values: str) -> SimpleNamespace:
    return SimpleNamespace(name=name, values=[SimpleNamespace(key=key, value=value) for key, value in values.items()])


def full_report(node_name: str, count: int) -> list[SimpleNamespace]:
    by_report: dict[str, dict[str, str]] = {}
    for report, key in COUNTER_KEYS.values():
        by_report.setdefault(report, {})[key] = str(count)
    return [status(f"{node_name}: {report}", **values) for report, values in by_report.items()]


def test_only_the_named_nodes_statuses_are_read():
    statuses = [*full_report("/flight_1/eskf_node", 7), *full_report("/flight_0/eskf_node", 3)]
    assert counters_of(node_reports(statuses, "/flight_0/eskf_node")) == dict.fromkeys(COUNTER_KEYS, 3)


def test_a_report_without_every_counter_gives_none():
    statuses = [status("/a/eskf_node: imu", received="5")]
    assert counters_of(node_reports(statuses, "/a/eskf_node")) is None
