"""StampOrder: two streams delivered in any order within the window come out in stamp order."""

import math

import numpy as np
import pytest

from uwb_eskf.core.measurements import ImuSample, TdoaMeasurement
from uwb_eskf.core.stamp_order import StampOrder

ZERO = (0.0, 0.0, 0.0)


def imu(time_s):
    return ImuSample(time_s, ZERO, ZERO)


def tdoa(time_s):
    return TdoaMeasurement(time_s, 0, 1, 0.5)


def released(order, measurements):
    return [m for measurement in measurements for m in order.push(measurement)]


def delivered_with_delays(measurements, max_delay_s, rng):
    """A delivery order: each stream keeps its own order, each measurement up to max_delay_s late."""
    delivery_s = {}
    for kind in (ImuSample, TdoaMeasurement):
        stream = [m for m in measurements if type(m) is kind]
        stamps_s = np.array([m.time_s for m in stream])
        late_s = np.maximum.accumulate(stamps_s + rng.uniform(0, max_delay_s, len(stream)))
        delivery_s.update({id(m): s for m, s in zip(stream, late_s, strict=True)})
    return sorted(measurements, key=lambda m: delivery_s[id(m)])


@pytest.mark.parametrize("seed", range(5))
def test_any_delivery_within_the_window_gives_the_stamp_order(seed):
    rng = np.random.default_rng(seed)
    measurements = sorted([imu(t) for t in np.arange(0.0, 2.0, 0.001)]
                          + [tdoa(t) for t in np.sort(rng.uniform(0.0, 2.0, 800))], key=lambda m: m.time_s)
    order = StampOrder(0.05)
    out = released(order, delivered_with_delays(measurements, 0.04, rng)) + order.drain()
    assert out == measurements
    assert order.out_of_stamp_order == 0


def test_the_imu_sample_comes_first_at_equal_stamps():
    order = StampOrder(0.1)
    assert released(order, [tdoa(1.0), imu(1.0), imu(1.001), tdoa(1.002)]) == [imu(1.0), tdoa(1.0), imu(1.001)]


def test_without_a_window_each_measurement_is_released_as_it_arrives():
    order = StampOrder(0.0)
    assert [order.push(m) for m in (imu(1.0), tdoa(0.9), imu(1.1))] == [[imu(1.0)], [tdoa(0.9)], [imu(1.1)]]
    assert order.out_of_stamp_order == 1


def test_a_stalled_stream_holds_the_other_for_the_window_only():
    order = StampOrder(0.0105)
    samples = [imu(t) for t in np.arange(0.0, 0.0305, 0.001)]  # 0 … 30 ms, no TDOA
    out = released(order, samples)
    assert out == samples[:20]  # up to 19 ms: 10.5 ms or more before the newest
    assert order.drain() == samples[20:]


def test_a_measurement_later_than_the_window_is_counted_out_of_stamp_order():
    order = StampOrder(0.01)
    out = released(order, [imu(0.0), imu(0.005), imu(0.02), tdoa(0.001)])
    assert out == [imu(0.0), imu(0.005), tdoa(0.001)]
    assert order.out_of_stamp_order == 1


def test_a_stream_going_back_in_time_first_releases_what_it_held():
    order = StampOrder(0.1)
    assert released(order, [imu(5.0), imu(5.001), imu(1.0)]) == [imu(5.0), imu(5.001)]
    assert order.drain() == [imu(1.0)]


def test_a_looped_recordings_tdoa_jumping_back_first_wait_for_the_imus_jump():
    order = StampOrder(0.1)
    out = released(order, [imu(5.0), tdoa(5.0005), imu(5.001), tdoa(0.5), imu(5.002), imu(0.4), imu(0.6)])
    # The last lap's IMU still arriving goes first; the new lap's TDOA waits for its IMU.
    assert out == [imu(5.0), tdoa(5.0005), imu(5.001), imu(5.002), imu(0.4), tdoa(0.5)]
    assert order.drain() == [imu(0.6)]


def test_a_step_back_within_the_window_is_reordering_not_a_new_lap():
    order = StampOrder(0.1)
    assert released(order, [tdoa(1.0), tdoa(0.99), imu(1.001)]) == [tdoa(1.0), tdoa(0.99)]
    assert order.drain() == [imu(1.001)]


def test_a_non_finite_stamp_of_the_other_stream_passes_the_held_ones():
    order = StampOrder(0.1)
    out = released(order, [imu(1.0), tdoa(math.nan)])
    assert len(out) == 1 and math.isnan(out[0].time_s)
    assert order.drain() == [imu(1.0)]


def test_a_non_finite_stamp_in_the_held_stream_releases_them_first():
    order = StampOrder(0.1)
    out = released(order, [imu(1.0), imu(math.nan)])
    assert out[0] == imu(1.0) and math.isnan(out[1].time_s) and len(out) == 2


@pytest.mark.parametrize("window_s", [-0.1, math.inf, math.nan])
def test_the_window_must_be_finite_and_not_negative(window_s):
    with pytest.raises(ValueError, match="history length must be a finite number ≥ 0 s"):
        StampOrder(window_s)


def test_the_imu_lead_is_the_newest_imu_stamp_less_the_newest_tdoa_stamp():
    order = StampOrder(1.0)
    released(order, [imu(2.0)])
    assert order.imu_lead_s == math.inf  # no TDOA yet
    released(order, [tdoa(1.5), imu(2.5), tdoa(1.7)])
    assert order.imu_lead_s == pytest.approx(0.8)
