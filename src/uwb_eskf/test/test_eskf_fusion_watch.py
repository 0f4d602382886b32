"""Stretches without a fused TDOA: overdue only while enough pairs arrive; the longest is kept."""

from uwb_eskf.core.lockout import FusionWatch

PAIRS = [(0, 1), (1, 2), (2, 3), (3, 4)]


def rejected(watch, start_s, end_s, pairs, step_s=0.01):
    """Feed unfused TDOA cycling through `pairs`; True if the watch ever said overdue."""
    overdue, k = False, 0
    time_s = start_s
    while time_s <= end_s:
        overdue |= watch.not_fused(time_s, pairs[k % len(pairs)], "rejected by the gate")
        time_s, k = time_s + step_s, k + 1
    return overdue


def test_a_stretch_longer_than_the_limit_with_four_pairs_is_overdue():
    watch = FusionWatch(0.5)
    watch.restart(10.0)
    assert rejected(watch, 10.0, 10.6, PAIRS)


def test_a_stretch_with_too_few_pairs_to_locate_the_tag_is_not():
    watch = FusionWatch(0.5)
    watch.restart(10.0)
    assert not rejected(watch, 10.0, 12.0, PAIRS[:3])


def test_a_fused_tdoa_starts_a_new_stretch():
    watch = FusionWatch(0.5)
    watch.restart(10.0)
    rejected(watch, 10.0, 10.4, PAIRS)
    watch.fused(10.4)
    assert not rejected(watch, 10.41, 10.8, PAIRS)


def test_nothing_counts_before_tracking_starts():
    watch = FusionWatch(0.5)
    assert not rejected(watch, 0.0, 2.0, PAIRS)
    assert watch.longest is None


def test_the_longest_stretch_is_kept_with_its_pairs_and_cause():
    watch = FusionWatch(5.0)
    watch.restart(1.0)
    rejected(watch, 1.0, 1.6, PAIRS)
    watch.fused(2.0)
    rejected(watch, 2.0, 2.2, PAIRS)
    longest = watch.longest
    assert (longest.start_s, longest.pairs, longest.cause) == (1.0, 4, "rejected by the gate")
    assert abs(longest.duration_s - 0.6) < 0.011
