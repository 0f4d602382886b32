"""eskf_node's counters as its /diagnostics report them (uwb_eskf.core.health): what the
evaluation checks a recording against. Reads any DiagnosticStatus-like objects: rclpy's
messages and rosbags' alike."""

from __future__ import annotations

from collections.abc import Iterable

# The counters the evaluation reads: {name: (report, key)}.
COUNTER_KEYS = {"imu": ("imu", "received"), "tdoa": ("tdoa", "received"), "rejected": ("tdoa", "rejected"),
                "stale": ("tdoa", "stale"), "odometry": ("output", "published"),
                "long_forecasts": ("output", "forecasts beyond max_output_lag_s"),
                "recoveries": ("estimator", "recoveries")}


def node_reports(statuses: Iterable, node_name: str) -> dict[str, dict[str, str]]:
    """{report: {key: value}} of the statuses named "`node_name`: report" (other nodes share
    /diagnostics)."""
    prefix = f"{node_name}: "
    return {status.name.removeprefix(prefix): {value.key: value.value for value in status.values}
            for status in statuses if status.name.startswith(prefix)}


def counters_of(reports: dict[str, dict[str, str]]) -> dict[str, int] | None:
    """The COUNTER_KEYS values in `reports` (as `node_reports` returns); None when one is missing."""
    try:
        return {name: int(reports[report][key]) for name, (report, key) in COUNTER_KEYS.items()}
    except (KeyError, ValueError):
        return None
