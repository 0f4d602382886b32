"""The sniffer's 40-bit clock maps to host time at arrival, not at the (later, jittery) read."""

import random

from lps_driver.core.clock_mapping import SnifferClockUnwrapper, SnifferToHostClock
from lps_driver.core.dw1000 import TICK_FREQUENCY_HZ

WRAP = 1 << 40


def test_unwrapper_counts_on_across_the_40_bit_wrap():
    unwrapper = SnifferClockUnwrapper()
    assert unwrapper.unwrap(WRAP - 100) == WRAP - 100
    assert unwrapper.unwrap(50) == WRAP + 50
    assert unwrapper.unwrap(49) == WRAP + 49  # slightly older frame of the same read


def test_host_time_is_arrival_time_despite_read_latency_and_drift():
    rng = random.Random(1)
    drift = 35e-6
    clock = SnifferToHostClock()
    host_start_s, tick_start = 1_700_000_000.0, 123_456_789_000
    errors = []
    for k in range(8000):  # 20 s at 400 frames/s
        arrival_s = k / 400.0
        ticks = tick_start + round(arrival_s * TICK_FREQUENCY_HZ * (1 + drift))
        latency_s = 0.0002 + rng.expovariate(1 / 0.003)  # USB + scheduling, never negative
        clock.add(ticks, host_start_s + arrival_s + latency_s)
        if k > 400:
            errors.append(clock.host_time_s(ticks) - (host_start_s + arrival_s))
    assert max(abs(error - 0.0002) for error in errors) < 0.0005
    assert abs(clock.drift_ppm - 35.0) < 1.0


def test_reset_forgets_the_old_sniffer_session():
    clock = SnifferToHostClock()
    clock.add(10_000, 5.0)
    clock.reset()
    assert not clock.ready
