"""When a position fix may start the filter: most TDOA explained, or, at rest, a majority
explained twice over in separate windows."""

from __future__ import annotations

import numpy as np
import pytest

from uwb_eskf.core.fixes import FixScheduler
from uwb_eskf.core.measurements import TdoaMeasurement

TDOA_RATE_HZ = 400.0
STILL_AT_M = np.array([1.0, -0.5, 1.2])


def still_tdoa(anchor_positions, start_s: float, duration_s: float, position_m=STILL_AT_M, nlos_share: float = 0.3,
               seed: int = 0) -> list[TdoaMeasurement]:
    """A tag at `position_m`: every pair in turn, LOS noise 5 cm, `nlos_share` of the pairs
    biased by 0.8 m (the same pairs always: walls do not move)."""
    rng = np.random.default_rng(seed)
    ids = sorted(anchor_positions)
    pairs = [(a, b) for a in ids for b in ids if a != b]
    biased = set(rng.choice(len(pairs), int(nlos_share * len(pairs)), replace=False).tolist())
    measurements = []
    for k, time_s in enumerate(np.arange(start_s, start_s + duration_s, 1.0 / TDOA_RATE_HZ)):
        index = k % len(pairs)
        a, b = pairs[index]
        diff = (np.linalg.norm(position_m - anchor_positions[b]) - np.linalg.norm(position_m - anchor_positions[a])
                + rng.normal(0.0, 0.05) + (0.8 if index in biased else 0.0))
        measurements.append(TdoaMeasurement(float(time_s), a, b, float(diff)))
    return measurements


def first_fix(scheduler: FixScheduler, measurements: list[TdoaMeasurement], at_rest: bool):
    """(time s, fix) of the first passing fix over `measurements`, or None."""
    for measurement in measurements:
        scheduler.record(measurement)
        fix = scheduler.due_fix(measurement.time_s, at_rest)
        if fix is not None:
            return measurement.time_s, fix
    return None


@pytest.fixture
def scheduler(config, anchor_positions):
    return FixScheduler(config, anchor_positions)


def test_a_moving_vehicle_in_a_cluttered_place_gets_no_fix(scheduler, anchor_positions):
    """70% explained is short of fix_min_inlier_fraction: a moving window may be blurred."""
    assert first_fix(scheduler, still_tdoa(anchor_positions, 0.0, 3.0), at_rest=False) is None


def test_a_vehicle_at_rest_in_a_cluttered_place_starts_once_a_separate_window_agrees(scheduler, config,
                                                                                    anchor_positions):
    found = first_fix(scheduler, still_tdoa(anchor_positions, 0.0, 3.0), at_rest=True)
    assert found is not None
    time_s, fix = found
    assert time_s >= config.fix_window_s  # one window's candidate alone does not pass
    assert np.linalg.norm(fix.position_m - STILL_AT_M) < 0.1
    assert config.fix_min_inlier_fraction_at_rest <= fix.inlier_fraction < config.fix_min_inlier_fraction


def test_moving_in_between_forgets_the_earlier_window_at_rest(scheduler, config, anchor_positions):
    measurements = still_tdoa(anchor_positions, 0.0, 3.0)
    window_s = config.fix_window_s
    rest = [m for m in measurements if m.time_s < 0.8 * window_s]
    assert first_fix(scheduler, rest, at_rest=True) is None  # less than two separate windows
    moving = [m for m in measurements if 0.8 * window_s <= m.time_s < 3 * window_s]
    assert first_fix(scheduler, moving, at_rest=False) is None
    again = [m for m in measurements if 3 * window_s <= m.time_s]
    time_s, _ = first_fix(scheduler, again, at_rest=True)
    assert time_s >= 4 * window_s  # a separate window at rest since it stopped, not the one before
