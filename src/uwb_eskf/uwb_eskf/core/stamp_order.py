"""IMU samples and TDOA measurements in stamp order, however their two streams are delivered.

A live node takes IMU and TDOA from two subscriptions: each stream arrives in its own order,
but which of the two a loaded machine delivers first is chance, and the estimate depends on
it. `StampOrder` holds a measurement until the other stream has passed its stamp, or until
its own stream has run `window_s` of stamps further (the other one has stalled), and then
releases it; so any delivery within the window gives one processing order, the one a
recording's stamps give (IMU first at equal stamps). What is held waits: a runner that must
not wait forecasts over the held IMU (`Forecast`). Window 0 releases everything on arrival.

A stream whose stamps go back (a looped bag, a reset clock) or are not finite releases what
it held first: there is no order to restore across a time jump, and the estimator's input
checks judge it.
"""

from __future__ import annotations

import math
from collections import deque

from uwb_eskf.core.measurements import ImuSample, Measurement
from uwb_eskf.core.records import Counters


def _precedes(earlier: Measurement, later: Measurement) -> bool:
    """Stamp order across the streams, IMU first at equal stamps (it propagates to the update)."""
    return earlier.time_s < later.time_s or (earlier.time_s == later.time_s and type(earlier) is ImuSample)


class StampOrder:
    def __init__(self, window_s: float, counters: Counters) -> None:
        if not (0.0 <= window_s < math.inf):
            raise ValueError(f"history length must be a finite number ≥ 0 s, got {window_s!r}")
        self.window_s = window_s
        self._held: deque[Measurement] = deque()  # of one stream only: both would release each other
        self._last_imu_s = self._last_tdoa_s = -math.inf  # stamps of the last released of each stream
        self._counters = counters  # counts `out_of_stamp_order`

    @property
    def held(self) -> deque[Measurement]:
        """What is held, oldest first: measurements of one stream only. Read, never change."""
        return self._held

    def push(self, measurement: Measurement) -> list[Measurement]:
        """Take one measurement as it arrives; those it releases, in processing order."""
        if not self.window_s:  # arrival order: nothing is ever held
            self._mark_one(measurement)
            return [measurement]
        held, released = self._held, []
        if held and type(held[0]) is not type(measurement):
            while held and _precedes(held[0], measurement):
                released.append(held.popleft())
            if held:  # the other stream is still ahead: this one goes first
                released.append(measurement)
                return self._mark(released)
        elif held and not measurement.time_s >= held[-1].time_s:
            released.extend(held)
            held.clear()
        if not math.isfinite(measurement.time_s):
            released.append(measurement)
            return self._mark(released)
        held.append(measurement)
        while held and held[-1].time_s - held[0].time_s >= self.window_s:
            released.append(held.popleft())
        return self._mark(released)

    def drain(self) -> list[Measurement]:
        """Everything still held (the end of a recording)."""
        released = list(self._held)
        self._held.clear()
        return self._mark(released)

    def _mark(self, released: list[Measurement]) -> list[Measurement]:
        for measurement in released:
            self._mark_one(measurement)
        return released

    def _mark_one(self, measurement: Measurement) -> None:
        """Count `measurement` when the other stream has already gone past it (`_precedes`
        written out: this runs for every measurement); it is released."""
        time_s = measurement.time_s
        if type(measurement) is ImuSample:
            if time_s <= self._last_tdoa_s:
                self._counters.out_of_stamp_order += 1
            self._last_imu_s = time_s
        else:
            if time_s < self._last_imu_s:
                self._counters.out_of_stamp_order += 1
            self._last_tdoa_s = time_s
