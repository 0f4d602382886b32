"""The sniffer's 40-bit clock maps to host time at arrival, not at the (later, jittery) read."""

import random

from lps_driver.core.clock_mapping import SnifferClockUnwrapper, SnifferToHostClock
from lps_driver.core.dw1000 import TICK_FREQUENCY_HZ

WRAP = 1 << 40


def test_unwrapper_counts_on_across_the_40_bit_wrap():
    unwrapper = SnifferClockUnwrapper()
    assert unwrapper.unwrap(WRAP - 100) == WRAP - 100
    assert unwrapper.unwrap(50) == WRAP + 50


def test_unwrapper_keeps_a_slightly_older_frame_before_the_newer_one():
    unwrapper = SnifferClockUnwrapper()
    unwrapper.unwrap(50)
    assert unwrapper.unwrap(49) == 49  # not one wrap later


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


def feed_regular(clock, start_tick: int, host_start_s: float, frames: int, latency_s: float = 0.001) -> None:
    for k in range(frames):
        clock.add(start_tick + round(k / 400.0 * TICK_FREQUENCY_HZ), host_start_s + k / 400.0 + latency_s)


def test_one_wild_timestamp_leaves_the_mapping_alone():
    clock = SnifferToHostClock()
    feed_regular(clock, 10**12, 100.0, 2000)
    before = clock.host_time_s(10**12)
    clock.add(10**12 + round(1e4 * TICK_FREQUENCY_HZ), 105.0)  # a bogus frame claiming 10,000 s later
    assert clock.host_time_s(10**12) == before
    assert clock.ignored_readings == 1


def test_sniffer_clock_restart_is_followed_after_a_few_frames():
    clock = SnifferToHostClock()
    feed_regular(clock, 10**12, 100.0, 2000)  # 5 s
    feed_regular(clock, 0, 105.0, 10)  # the sniffer restarted from zero
    assert clock.restarts == 1
    assert abs(clock.host_time_s(round(0.02 * TICK_FREQUENCY_HZ)) - 105.021) < 0.001


def test_a_stalled_host_reading_a_backlog_does_not_bend_the_rate():
    clock = SnifferToHostClock()
    for k in range(12000):  # 30 s; every 3 s the host stalls 0.4 s and then reads the backlog at once
        arrival_s = k / 400.0
        read_s = arrival_s + 0.001 if arrival_s % 3.0 > 0.4 else arrival_s - arrival_s % 3.0 + 0.401
        clock.add(round(arrival_s * TICK_FREQUENCY_HZ * (1 + 20e-6)), 1000.0 + read_s)
    assert abs(clock.drift_ppm - 20.0) < 0.5


def test_a_host_stalled_for_a_second_keeps_stamping_arrival_times():
    clock = SnifferToHostClock()
    feed_regular(clock, 10**12, 100.0, 2000)  # 5 s on time
    stalled = [10**12 + round((5.0 + k / 400.0) * TICK_FREQUENCY_HZ) for k in range(400)]
    for ticks in stalled:  # the next second's frames, all read once the host wakes at 106.0 s
        clock.add(ticks, 106.0)
    feed_regular(clock, stalled[-1] + round(TICK_FREQUENCY_HZ / 400.0), 106.0025, 400)
    assert clock.restarts == 0
    assert clock.delayed_readings > 0
    assert abs(clock.host_time_s(stalled[0]) - 105.001) < 0.001  # when it reached the sniffer


def test_a_sniffer_clock_that_goes_back_by_a_second_restarts_the_fit():
    clock = SnifferToHostClock()
    feed_regular(clock, 10**12, 100.0, 2000)  # 5 s
    feed_regular(clock, 10**12 + round(4.0 * TICK_FREQUENCY_HZ), 105.0, 10)  # ticks a second behind
    assert clock.restarts == 1
    assert clock.delayed_readings == 0
