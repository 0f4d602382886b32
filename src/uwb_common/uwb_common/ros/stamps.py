"""builtin_interfaces/Time from seconds: one rounding rule (split_seconds) for every node."""

from builtin_interfaces.msg import Time

from uwb_common.core.time_stamps import split_seconds


def to_stamp(time_s: float) -> Time:
    seconds, nanoseconds = split_seconds(time_s)
    return Time(sec=seconds, nanosec=nanoseconds)
