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
checks judge it. A jump back by more than the window starts a new epoch of that stream, and
every measurement of an earlier epoch precedes those of a later one: when a looped bag's TDOA
go back before its IMU does, they wait for the IMU's jump (up to the window) instead of
being fused against the last lap's state and lost, and the last lap's IMU still arriving
goes first.
"""

from __future__ import annotations

import math
from collections import deque

from uwb_eskf.core.measurements import ImuSample, Measurement, TdoaMeasurement


def _precedes(earlier: Measurement, earlier_epoch: int, later: Measurement, later_epoch: int) -> bool:
    """Stamp order across the streams: by epoch, then stamp, IMU first at equal stamps (it
    propagates to the update)."""
    if earlier_epoch != later_epoch:
        return earlier_epoch < later_epoch
    return earlier.time_s < later.time_s or (earlier.time_s == later.time_s and type(earlier) is ImuSample)


class StampOrder:
    def __init__(self, window_s: float) -> None:
        if not (0.0 <= window_s < math.inf):
            raise ValueError(f"history length must be a finite number ≥ 0 s, got {window_s!r}")
        self.window_s = window_s
        self._held: deque[Measurement] = deque()  # of one stream and epoch only: both would release each other
        self._held_epoch = 0
        self._epoch = {ImuSample: 0, TdoaMeasurement: 0}  # per stream: its jumps back by more than the window
        self._arrived_s = {ImuSample: -math.inf, TdoaMeasurement: -math.inf}  # per stream: the newest stamp
        self._last_imu_s = self._last_tdoa_s = -math.inf  # stamps of the last released of each stream
        self.out_of_stamp_order = 0  # measurements released after the other stream went past them

    @property
    def held(self) -> deque[Measurement]:
        """What is held, oldest first: measurements of one stream only. Read, never change."""
        return self._held

    @property
    def imu_lead_s(self) -> float:
        """How far the newest IMU stamp that arrived is ahead of the newest TDOA stamp (s; inf
        before any TDOA, nan before any measurement)."""
        return self._arrived_s[ImuSample] - self._arrived_s[TdoaMeasurement]

    def push(self, measurement: Measurement) -> list[Measurement]:
        """Take one measurement as it arrives; those it releases, in processing order."""
        if not self.window_s:  # arrival order: nothing is ever held
            self._mark_one(measurement)
            return [measurement]
        held, released = self._held, []
        epoch = self._epoch_of(measurement)
        if held and type(held[0]) is not type(measurement):
            while held and _precedes(held[0], self._held_epoch, measurement, epoch):
                released.append(held.popleft())
            if held:  # the other stream is still ahead: this one goes first
                released.append(measurement)
                return self._mark(released)
        elif held and not (measurement.time_s >= held[-1].time_s and epoch == self._held_epoch):
            released.extend(held)
            held.clear()
        if not math.isfinite(measurement.time_s):
            released.append(measurement)
            return self._mark(released)
        held.append(measurement)
        self._held_epoch = epoch
        while held and held[-1].time_s - held[0].time_s >= self.window_s:
            released.append(held.popleft())
        return self._mark(released)

    def _epoch_of(self, measurement: Measurement) -> int:
        """The epoch of its stream, a new one when it jumps back by more than the window."""
        kind, time_s = type(measurement), measurement.time_s
        if time_s < self._arrived_s[kind] - self.window_s:
            self._epoch[kind] += 1
        if math.isfinite(time_s):
            self._arrived_s[kind] = time_s
        return self._epoch[kind]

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
                self.out_of_stamp_order += 1
            self._last_imu_s = time_s
        else:
            if time_s < self._last_imu_s:
                self.out_of_stamp_order += 1
            self._last_tdoa_s = time_s
