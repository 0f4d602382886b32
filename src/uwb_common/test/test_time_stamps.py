"""Seconds split into builtin_interfaces/Time fields."""

from uwb_common.core.time_stamps import split_seconds


def test_seconds_split_into_whole_seconds_and_nanoseconds():
    assert split_seconds(12.25) == (12, 250_000_000)


def test_rounding_up_to_a_whole_second_carries_into_sec():
    assert split_seconds(3.9999999999) == (4, 0)


def test_negative_time_keeps_nanoseconds_non_negative():
    assert split_seconds(-0.25) == (-1, 750_000_000)
