"""play's last line: written by play, read by whoever ran it (the live evaluation, the tests)."""

from __future__ import annotations

import re
from dataclasses import dataclass


def summary_line(published_by_topic: dict[str, int], elapsed_s: float, late: int, held_back: int) -> str:
    per_topic = ", ".join(f"{name} {count}" for name, count in published_by_topic.items())
    return (f"play: published {sum(published_by_topic.values())} messages ({per_topic}) in {elapsed_s:.1f} s "
            f"({late} more than 5 ms late, held back {held_back} times by a slow subscriber)")


@dataclass(frozen=True)
class PlaySummary:
    """What play's last line says, for a caller that ran it."""

    published: dict[str, int]  # {topic: messages published on it}
    elapsed_s: float  # from the first message to the end
    held_back: int  # times a slow reliable subscriber held the player back


_SUMMARY = re.compile(r"^play: published \d+ messages \(([^)]*)\) in ([\d.]+) s \(\d+ more than 5 ms late, "
                      r"held back (\d+) times", re.MULTILINE)


def read_summary(output: str) -> PlaySummary | None:
    """The summary line in play's `output`; None without one (play did not get to the end)."""
    match = _SUMMARY.search(output)
    if match is None:
        return None
    counts, elapsed_s, held_back = match.groups()
    published = {name: int(count) for name, count in (item.rsplit(" ", 1) for item in counts.split(", ") if item)}
    return PlaySummary(published, float(elapsed_s), int(held_back))
