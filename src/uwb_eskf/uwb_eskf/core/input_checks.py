"""Recordings that cannot be what they claim: wrong units, anchors that do not fit, and why an
estimator produced nothing. Each check returns the problem in a sentence, or None.

A replay that runs on such input gives an empty or plausible-looking but wrong result; these
checks say so before (units, anchors) or after (no estimate) the run.
"""

from __future__ import annotations

import numpy as np

from uwb_common.core.anchors import AnchorConstellation
from uwb_common.core.imu import GRAVITY_M_S2
from uwb_eskf.core.estimator import Phase, UwbImuEstimator

# A rigid body's specific force has gravity's magnitude on average; in g it is ~1, in mg ~1000.
_SPECIFIC_FORCE_RANGE_M_S2 = (0.3 * GRAVITY_M_S2, 3.0 * GRAVITY_M_S2)
# A handheld or a drone turns well below this on average (rad/s); deg/s reads 57× larger.
_MEDIAN_RATE_LIMIT_RAD_S = 10.0
# Anchors of one indoor constellation lie within this of each other (m); millimetres read 1000×.
_LARGEST_SPAN_M = 200.0
# A TDOA cannot exceed its anchors' distance; this much beyond it is not noise (m).
_BASELINE_SLACK_M = 1.0
# A tag flies among its anchors: truth this far outside their box is in another frame (m).
_TRUTH_OUTSIDE_M = 10.0


def imu_unit_problem(imu: np.ndarray) -> str | None:
    """IMU rows (stamp, specific force m/s² (3), rate rad/s (3)) in other units."""
    if len(imu) == 0:
        return None
    force = float(np.median(np.linalg.norm(imu[:, 1:4], axis=1)))
    rate = float(np.median(np.linalg.norm(imu[:, 4:7], axis=1)))
    low, high = _SPECIFIC_FORCE_RANGE_M_S2
    if not low <= force <= high:
        unit = "g" if force < low else "a unit smaller than m/s² (mg?)"
        return (f"the IMU's specific force is {force:.3g} on average where gravity alone gives {GRAVITY_M_S2:.2f} "
                f"m/s²: it looks like {unit}")
    if rate > _MEDIAN_RATE_LIMIT_RAD_S:
        return f"the IMU's rate is {rate:.3g} on average, more than any vehicle turns in rad/s: it looks like deg/s"
    return None


def anchor_scale_problem(anchors: AnchorConstellation) -> str | None:
    span = float(np.ptp(anchors.positions_m, axis=0).max()) if len(anchors) else 0.0
    if span > _LARGEST_SPAN_M:
        return f"the anchors span {span:,.0f} m: are their positions in millimetres?"
    return None


def tdoa_fit_problem(tdoa: np.ndarray, anchors: AnchorConstellation) -> str | None:
    """Most TDOA (rows: stamp, a, b, diff m, variance) longer than their anchors' distance."""
    known = [row for row in tdoa.tolist() if int(row[1]) in anchors and int(row[2]) in anchors]
    if not known:
        return None
    baselines = np.array([np.linalg.norm(anchors.position_m(int(a)) - anchors.position_m(int(b)))
                          for _, a, b, _, _ in known])
    too_long = np.abs(np.array([row[3] for row in known])) > baselines + _BASELINE_SLACK_M
    if too_long.mean() > 0.5:
        return (f"{too_long.mean():.0%} of the TDOA are longer than their anchors' distance: the anchors file does "
                "not fit these measurements (another constellation, or other units)")
    return None


def no_estimate_reason(estimator: UwbImuEstimator, anchors: AnchorConstellation) -> str:
    """Why an estimator that saw a recording never tracked."""
    counters = estimator.counters
    if counters.imu == 0 or counters.imu == counters.imu_non_finite:
        return "no usable IMU sample"
    if estimator.phase is Phase.LEVELLING:
        return (f"the IMU was never still on average for {estimator.config.still_window_s:g} s (mean specific "
                "force of gravity's magnitude, small mean rate), so roll and pitch were never found (the vehicle "
                "must stand once before it is tracked)")
    unknown = sorted(counters.tdoa_unknown_anchor)
    usable_pairs = estimator.config.fix_min_pairs
    if counters.tdoa == 0:
        return "no TDOA measurement"
    if unknown:
        return (f"no multilateration fix: TDOA name anchors {unknown} that the anchors file lacks "
                f"({len(anchors)} anchors known: {list(anchors.ids)}); a fix needs {usable_pairs} distinct pairs")
    return (f"no multilateration fix explained {estimator.config.fix_min_inlier_fraction:.0%} of the TDOA of any "
            f"{estimator.config.fix_window_s:g} s window with {usable_pairs} distinct pairs")


def truth_frame_problem(truth: np.ndarray | None, anchors: AnchorConstellation) -> str | None:
    """Truth rows (stamp, x, y, z) far outside the anchors' box: another frame or origin."""
    if truth is None or len(truth) == 0 or len(anchors) == 0:
        return None
    low, high = anchors.positions_m.min(axis=0), anchors.positions_m.max(axis=0)
    outside = np.maximum(np.maximum(low - truth[:, 1:4], truth[:, 1:4] - high), 0.0)
    distance = float(np.median(np.linalg.norm(outside, axis=1)))
    if distance > _TRUTH_OUTSIDE_M:
        return (f"the truth lies {distance:,.0f} m outside the anchors' box: are they in another frame "
                "(or other units)?")
    return None


def recording_problems(imu: np.ndarray, tdoa: np.ndarray, truth: np.ndarray | None,
                       anchors: AnchorConstellation) -> list[str]:
    """Every problem the checks above find, in sentences."""
    problems = (imu_unit_problem(imu), anchor_scale_problem(anchors), tdoa_fit_problem(tdoa, anchors),
                truth_frame_problem(truth, anchors))
    return [problem for problem in problems if problem is not None]
