"""When TDOA and the prediction disagree, which is wrong: the position or the IMU.

A suspect block of updates whose newest fix disagrees with the state (`LockoutMonitor`,
`FixScheduler`) says that the state is wrong, not which part of it. `judge_drift` compares
the state with a fix of an earlier window too: a position knocked off (an outage, a
kidnapping, a bad start) disagrees by the same offset in both windows; an accelerometer bias
the filter has not learnt makes the dead-reckoned state run away from the TDOA, so the
disagreement grows between them. Re-initialising the position alone in that case starts the
same drift again (a 3 m/s² bias appearing in simulated flight took 4–6 re-initialisations in
14 s and was never learnt); the IMU's bias and velocity have to be opened to the data.

One anchor's TDOA off (an obstacle in front of it) is no such case: its share of the updates
is too small to make a block suspect, the robust weights outweigh them and its NLOS bias
state takes up what persists. (Widening that anchor's bias whenever most of its last 40
updates were down-weighted while the other anchors' were not fired 117-223 times on the
eight 2021-04-26 flights and took their mean motion RMSE from 0.243 to 0.30 m: tried,
2026-12-24.)
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np


class Culprit(enum.Enum):
    POSITION = "position"
    IMU = "imu"


@dataclass(frozen=True)
class Sighting:
    """A fix of one window and the state's antenna position at the window's middle (m)."""

    time_s: float
    fix_m: np.ndarray  # (3,)
    fix_covariance_m2: np.ndarray  # (3, 3)
    state_m: np.ndarray  # (3,)

    @property
    def disagreement_m(self) -> np.ndarray:
        return self.fix_m - self.state_m


@dataclass(frozen=True)
class Verdict:
    culprit: Culprit
    evidence: str


# A steady offset's disagreement changes by more than 2.5 std between two fixes in about one
# case in ten (three degrees of freedom). Taking an offset for a drift costs a few seconds of
# the accelerometer bias's accuracy; taking a drift for an offset, another re-initialisation
# and the same drift (at 3.0 a simulated 3 m/s² bias took up to three re-initialisations).
DRIFT_THRESHOLD = 2.5


def judge_drift(earlier: Sighting | None, newest: Sighting, threshold: float = DRIFT_THRESHOLD) -> Verdict:
    """The IMU when the disagreement changed between the two windows by more than `threshold`
    std of the two fixes' noise (Mahalanobis); else the position (also when no earlier fix
    passed: nothing shows a drift)."""
    if earlier is None:
        return Verdict(Culprit.POSITION, "no earlier fix to show a drift: the position is off")
    growth_m = newest.disagreement_m - earlier.disagreement_m
    covariance = earlier.fix_covariance_m2 + newest.fix_covariance_m2
    distance = float(np.sqrt(growth_m @ np.linalg.solve(covariance, growth_m)))
    change = (f"{np.linalg.norm(earlier.disagreement_m):.2f} to {np.linalg.norm(newest.disagreement_m):.2f} m "
              f"in {newest.time_s - earlier.time_s:.1f} s ({distance:.1f} std of change)")
    if distance > threshold:
        return Verdict(Culprit.IMU, f"the disagreement with the fixes grew from {change}: the IMU's drift")
    return Verdict(Culprit.POSITION, f"the disagreement with the fixes went from {change}: the position is off")
