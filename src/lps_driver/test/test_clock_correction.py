"""The tag/anchor clock correction is trusted only when consecutive intervals agree."""

from lps_driver.core.clock_correction import ClockCorrection


def test_second_consistent_candidate_is_the_first_reliable_one():
    clock = ClockCorrection(max_clock_offset_ppm=50)
    assert clock.update(1 + 30e-6) is False
    assert clock.update(1 + 30e-6 + 1e-9) is True
    assert abs(clock.offset_ppm - 30.0) < 0.01


def test_outlier_is_unreliable_and_leaves_the_estimate():
    clock = ClockCorrection(max_clock_offset_ppm=50)
    for _ in range(5):
        clock.update(1 + 10e-6)
    assert clock.update(1 + 12e-6) is False
    assert abs(clock.offset_ppm - 10.0) < 1e-6
    assert clock.update(1 + 10e-6) is True


def test_candidate_outside_the_offset_range_never_starts_an_estimate():
    clock = ClockCorrection(max_clock_offset_ppm=50)
    assert clock.update(1 + 80e-6) is False
    assert clock.update(1 + 80e-6) is False
    assert clock.offset_ppm == 0.0


def test_estimate_restarts_after_the_anchor_clock_jumps():
    clock = ClockCorrection(max_clock_offset_ppm=50)
    for _ in range(5):
        clock.update(1 + 10e-6)
    results = [clock.update(1 - 20e-6) for _ in range(6)]
    assert results[-1] is True
    assert abs(clock.offset_ppm + 20.0) < 1e-6
