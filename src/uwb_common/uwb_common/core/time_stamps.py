"""Seconds ↔ the (sec, nanosec) pair of builtin_interfaces/Time, for every message type."""

from __future__ import annotations

NANOSECONDS_PER_SECOND = 1_000_000_000


def split_seconds(time_s: float) -> tuple[int, int]:
    """(sec, nanosec) of `time_s`, rounded to the nanosecond; nanosec is always in [0, 1e9)."""
    return divmod(round(time_s * NANOSECONDS_PER_SECOND), NANOSECONDS_PER_SECOND)
