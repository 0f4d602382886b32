"""Level and at rest, told apart from vibration: on simulated IMUs and on the real flights."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from uwb_bag.reader import UTIL_LAYOUT, read_topic_rows
from uwb_common.core.imu import GRAVITY_M_S2
from uwb_eskf.core.levelling import AttitudeBootstrap
from uwb_eskf.core.still import ImuBlocks

RATE_HZ = 1000.0


def imu_of(roll_rad, rate_rad_s, seed, accel_std_m_s2, gyro_std_rad_s, gyro_bias_rad_s=(0.0, 0.0, 0.0),
           duration_s=2.0):
    """IMU rows (t, f, ω) of a body that only rolls, by `roll_rad(t)` at `rate_rad_s(t)`
    about x, with white noise (vibration) of the given per-sample std."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, 1.0 / RATE_HZ)
    attitude = Rotation.from_euler("x", roll_rad(t)[:, None])
    force = attitude.inv().apply([0.0, 0.0, GRAVITY_M_S2]) + rng.normal(0.0, accel_std_m_s2, (t.size, 3))
    rate = np.zeros((t.size, 3))
    rate[:, 0] = rate_rad_s(t)
    rate += np.asarray(gyro_bias_rad_s) + rng.normal(0.0, gyro_std_rad_s, (t.size, 3))
    return np.column_stack([t, force, rate])


def blocks_of(imu, config):
    blocks = ImuBlocks(config.still_window_s)
    summaries = [blocks.add(tuple(row[1:4]), tuple(row[4:7]), 1.0 / RATE_HZ) for row in imu]
    return [block for block in summaries if block is not None]


def rocking(amplitude_rad, frequency_hz):
    """roll(t), rate(t) of an oscillation in roll."""
    omega = 2 * math.pi * frequency_hz
    return (lambda t: amplitude_rad * np.sin(omega * t)), (lambda t: amplitude_rad * omega * np.cos(omega * t))


def bootstrap_on(imu, config):
    bootstrap = AttitudeBootstrap(config)
    for row in imu:
        bootstrap.add(tuple(row[1:4]), tuple(row[4:7]), 1.0 / RATE_HZ)
    return bootstrap


def test_idling_motors_level_the_vehicle_on_the_mean_specific_force(config):
    """0.3 g and 17 °/s of vibration per sample, as on the ground before a 2021-04-25 take-off."""
    imu = imu_of(lambda t: np.full(t.shape, 0.1), lambda t: np.zeros(t.shape), 1, 3.0, 0.3)
    bootstrap = bootstrap_on(imu, config)
    assert bootstrap.levelled
    roll_rad = Rotation.from_quat(bootstrap.attitude, scalar_first=True).as_euler("ZYX")[2]
    assert roll_rad == pytest.approx(0.1, abs=0.03)


def test_a_vehicle_rocking_on_its_legs_is_levelled_but_gives_no_gyro_bias(config):
    roll, rate = rocking(math.radians(2.0), 1.3)
    bootstrap = bootstrap_on(imu_of(roll, rate, 2, 2.0, 0.2), config)
    assert bootstrap.levelled
    assert bootstrap.gyro_bias_rad_s == (0.0, 0.0, 0.0)


def test_an_imu_lying_on_a_table_is_at_rest_and_gives_its_gyro_bias(config):
    """A handheld's LSM9DS1 on a table: its datasheet noise, a 0.5 °/s zero-rate offset."""
    bias = (0.009, -0.004, 0.002)
    imu = imu_of(lambda t: np.zeros(t.shape), lambda t: np.zeros(t.shape), 3, 0.02, 0.002, bias)
    assert all(block.at_rest(config.rest_limits()) for block in blocks_of(imu, config))
    assert bootstrap_on(imu, config).gyro_bias_rad_s == pytest.approx(bias, abs=5e-4)


def test_a_hovering_vehicle_is_never_at_rest(config):
    """A hover's attitude corrections (1° at 2 Hz) under in-flight vibration."""
    roll, rate = rocking(math.radians(1.0), 2.0)
    imu = imu_of(roll, rate, 4, 0.5, 0.05, duration_s=10.0)
    assert not any(block.at_rest(config.rest_limits()) for block in blocks_of(imu, config))


def test_vibration_does_not_hide_rest_when_the_means_hold_still(config):
    """Strong white vibration on a body that does not move: its part means differ only as the
    noise measured on the block says they should."""
    imu = imu_of(lambda t: np.zeros(t.shape), lambda t: np.zeros(t.shape), 5, 0.5, 0.05, duration_s=10.0)
    verdicts = [block.at_rest(config.rest_limits()) for block in blocks_of(imu, config)]
    assert sum(verdicts) >= 0.9 * len(verdicts)


def _rest_heights_m(bag, config) -> list[float]:
    """The truth's height at the end of every block of the bag's IMU found at rest."""
    rows = read_topic_rows(bag, [UTIL_LAYOUT.imu_topic, UTIL_LAYOUT.truth_topic])  # not the TDOA: faster
    imu, truth = rows[UTIL_LAYOUT.imu_topic], rows[UTIL_LAYOUT.truth_topic]
    imu[:, 1:4] *= UTIL_LAYOUT.accel_scale
    imu[:, 4:7] *= UTIL_LAYOUT.gyro_scale
    blocks = ImuBlocks(config.still_window_s)
    heights = []
    for row, dt_s in zip(imu[1:], np.diff(imu[:, 0]), strict=True):
        block = blocks.add(tuple(row[1:4]), tuple(row[4:7]), dt_s)
        if block is not None and block.at_rest(config.rest_limits()):
            heights.append(float(np.interp(row[0], truth[:, 0], truth[:, 3])))
    return heights


@pytest.mark.slow
def test_on_every_real_flight_rest_is_found_on_the_ground_and_never_in_the_air(util_data_dir, config):
    """Every shipped flight, both days; the ground is below 0.06 m in the truth (the vehicle
    stands at 0.03 m)."""
    bags = sorted(util_data_dir.glob("*.bag"))
    heights = {bag.stem: _rest_heights_m(bag, config) for bag in bags}
    assert len(heights) >= 12
    assert {name: bool(found) and max(found) < 0.06 for name, found in heights.items()} == dict.fromkeys(
        heights, True), heights


def test_every_block_of_imu_stamps_at_unix_time_holds_the_same_samples(config):
    """1 kHz, 0.2 s blocks: 200 samples in four parts of 50, although the intervals' float64
    rounding leaves some sums a fraction of a µs short."""
    stamps_s = 1797890639.1 + np.arange(801) / RATE_HZ
    blocks = ImuBlocks(config.still_window_s)
    summaries = [blocks.add((0.0, 0.0, GRAVITY_M_S2), (0.0, 0.0, 0.0), dt_s) for dt_s in np.diff(stamps_s).tolist()]
    ends = [k for k, block in enumerate(summaries) if block is not None]
    assert np.all(np.diff(ends) == round(config.still_window_s * RATE_HZ))
    assert {block.samples_per_part for block in summaries if block is not None} == {RATE_HZ * config.still_window_s / 4}
