"""The emulator's real-time walk through a timeline, and the truth records it writes: shared by
lps_emulator and the emulated handheld (uwb_evaluation)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Iterator
from typing import TypeVar

from lps_driver.emulator.radio import RadioWorld, Reception
from uwb_common.core.signals import SignalRequest

T = TypeVar("T")


def scenario_record(world: RadioWorld) -> dict:
    return {
        "kind": "scenario",
        "protocol": world.scenario.protocol,
        "anchors": {str(a.anchor_id): list(a.position_m) for a in world.anchors.values()},
        "anchor_clock_ppm": {str(a.anchor_id): a.clock.offset_ppm for a in world.anchors.values()},
        "anchor_drift_ppm_per_s": {str(a.anchor_id): a.clock.drift_ppm_per_s for a in world.anchors.values()},
        "sniffer_clock_ppm": world.sniffer_clock.offset_ppm,
    }


class Lateness:
    """How late `paced` yielded its items behind their times (s): the largest lag and the mean;
    and how many it dropped for being later than its limit, of how many it was given."""

    def __init__(self) -> None:
        self.largest_s = 0.0
        self._total_s = 0.0
        self._count = 0
        self.dropped = 0

    def add(self, late_s: float) -> None:
        self.largest_s = max(self.largest_s, late_s)
        self._total_s += late_s
        self._count += 1

    @property
    def mean_s(self) -> float:
        return self._total_s / self._count if self._count else 0.0

    @property
    def given(self) -> int:
        return self._count + self.dropped


def paced(timeline: Iterable[T], time_of: Callable[[T], float], start_s: float, stop: SignalRequest,
          lateness: Lateness | None = None, max_late_s: float = math.inf) -> Iterator[T]:
    """Yield each item at start_s + time_of(item) on the host clock (`time.time()`, what the
    driver stamps with) until `stop` is set; `lateness` learns how far behind that it ran (a
    machine short of CPU). An item already more than `max_late_s` late is dropped, as a
    device's sample is that its link could not carry in time: real time goes on, and the
    walk ends on schedule however short of CPU the machine is."""
    for item in timeline:
        delay_s = start_s + time_of(item) - time.time()
        if delay_s > 0 and stop.wait(delay_s):
            return
        if stop.is_set():
            return
        if -delay_s > max_late_s:
            if lateness is not None:
                lateness.dropped += 1
            continue
        if lateness is not None:
            lateness.add(max(-delay_s, 0.0))
        yield item


def reception_record(start_s: float, reception: Reception) -> dict:
    """The truth line of a frame delivered complete."""
    return {"kind": "rx", "host_time_s": start_s + reception.time_s, "anchor": reception.anchor_id,
            "position_m": reception.tag_position_m}
