"""Map the sniffer's 40-bit DW1000 clock to host (ROS) time.

`SnifferClockUnwrapper` turns the wrapping 40-bit RX timestamps into an unbounded tick
count. `SnifferToHostClock` fits host_time = offset + ticks / rate through the *earliest*
host readings (a lower envelope), because a frame is read some time after it arrived but
never before: the fit then says when a packet reached the sniffer, not when the host got
around to reading it. The rate is refitted over a sliding window so crystal drift (tens
of ppm, changing with temperature) is tracked.
"""

from __future__ import annotations

from collections import deque

from lps_driver.core.dw1000 import SNIFFER_TIMESTAMP_BITS, TICK_FREQUENCY_HZ

_MODULUS = 1 << SNIFFER_TIMESTAMP_BITS


class SnifferClockUnwrapper:
    """40-bit timestamps -> monotonic ticks, assuming consecutive frames are < 2^39 ticks (8.6 s) apart."""

    def __init__(self) -> None:
        self._last: int | None = None

    def reset(self) -> None:
        self._last = None

    def unwrap(self, timestamp_ticks: int) -> int:
        if self._last is None:
            self._last = timestamp_ticks
            return timestamp_ticks
        step = (timestamp_ticks - self._last) % _MODULUS
        if step >= _MODULUS // 2:  # slightly older than the last frame (reordered within a read)
            step -= _MODULUS
        self._last += step
        return self._last


class SnifferToHostClock:
    """Lower-envelope fit of host time against sniffer ticks.

    The rate is the slope between the least delayed reading of the older half of the window
    and that of the newer half: late readings (a busy host, a backlog) never take part. A
    reading that disagrees with the fit by more than `max_jump_s` is ignored as a bogus
    timestamp, unless `jump_confirmations` in a row do: then the sniffer's clock really
    jumped (it restarted) and the fit starts again. A reading that is late while its ticks
    run on from the newest the fit has seen is the host's delay, never a jump: a host that
    stalls for a second and then reads its backlog keeps the fit, so what arrived meanwhile is
    still stamped when it reached the sniffer (counted in `delayed_readings`). Only early
    readings, or late ones with ticks behind the newest (the clock went back), confirm a jump.
    """

    def __init__(self, bucket_s: float = 0.5, window_s: float = 30.0, max_offset_ppm: float = 200.0,
                 max_jump_s: float = 0.5, jump_confirmations: int = 5) -> None:
        self._bucket_ticks = bucket_s * TICK_FREQUENCY_HZ
        self._max_buckets = max(4, round(window_s / bucket_s))
        self._max_rate_error = max_offset_ppm * 1e-6
        self._max_jump_s = max_jump_s
        self._jump_confirmations = jump_confirmations
        self._minima: deque[tuple[int, float]] = deque()  # per bucket: (ticks, host s) of the least delayed
        self._rate_hz = TICK_FREQUENCY_HZ
        self._origin: tuple[int, float] | None = None  # the least delayed reading: a point on the line
        self._jumps_in_a_row = 0
        self._newest_ticks: int | None = None  # of the readings that were the clock's own
        self.ignored_readings = 0
        self.delayed_readings = 0
        self.restarts = 0

    @property
    def ready(self) -> bool:
        return self._origin is not None

    @property
    def drift_ppm(self) -> float:
        """How much faster the sniffer's clock runs than the host's, in ppm."""
        return (self._rate_hz / TICK_FREQUENCY_HZ - 1.0) * 1e6

    def reset(self) -> None:
        self._minima.clear()
        self._rate_hz = TICK_FREQUENCY_HZ
        self._origin = None
        self._jumps_in_a_row = 0
        self._newest_ticks = None

    def add(self, ticks: int, host_time_s: float) -> None:
        """One observation: the frame stamped `ticks` had arrived by `host_time_s`."""
        lateness_s = 0.0 if self._origin is None else host_time_s - self.host_time_s(ticks)
        if lateness_s > self._max_jump_s and ticks >= self._newest_ticks:
            self.delayed_readings += 1  # read late, its ticks on time: the host's delay
            self._newest_ticks = ticks
            return
        if abs(lateness_s) > self._max_jump_s:
            self._jumps_in_a_row += 1
            if self._jumps_in_a_row < self._jump_confirmations:
                self.ignored_readings += 1
                return
            self.reset()
            self.restarts += 1
        self._jumps_in_a_row = 0
        self._newest_ticks = ticks if self._newest_ticks is None else max(ticks, self._newest_ticks)
        if self._minima and ticks // self._bucket_ticks == self._minima[-1][0] // self._bucket_ticks:
            if self._delay(ticks, host_time_s) >= self._delay(*self._minima[-1]):
                return
            self._minima[-1] = (ticks, host_time_s)
        else:
            self._minima.append((ticks, host_time_s))
            if len(self._minima) > self._max_buckets:
                self._minima.popleft()
            self._fit_rate()
        self._origin = min(self._minima, key=lambda point: self._delay(*point))

    def host_time_s(self, ticks: int) -> float:
        if self._origin is None:
            raise RuntimeError("no observation yet")
        origin_ticks, origin_host_s = self._origin
        return origin_host_s + (ticks - origin_ticks) / self._rate_hz

    def _delay(self, ticks: int, host_time_s: float) -> float:
        """How late a reading is relative to the current rate (up to a common constant), s."""
        return host_time_s - ticks / self._rate_hz

    def _fit_rate(self) -> None:
        closed = list(self._minima)[:-1]  # the newest bucket may still improve
        if len(closed) < 4:
            return
        half = len(closed) // 2
        older = min(closed[:half], key=lambda point: self._delay(*point))
        newer = min(closed[half:], key=lambda point: self._delay(*point))
        if newer[1] <= older[1]:
            return
        rate_hz = (newer[0] - older[0]) / (newer[1] - older[1])
        if abs(rate_hz / TICK_FREQUENCY_HZ - 1.0) <= self._max_rate_error:
            self._rate_hz = rate_hz
