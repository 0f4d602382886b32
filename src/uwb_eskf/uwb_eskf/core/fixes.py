"""Position fixes from the recent TDOA: when one is due, and whether it may be trusted.

A fix is a robust, bounded multilateration of the last `fix_window_s` of TDOA. It passes
only when it explains at least `fix_min_inlier_fraction` of them with `fix_min_pairs`
distinct pairs, so ground-phase data (off by metres) cannot start or reset the filter. A
vehicle at rest has no motion inside its window to blur the fix: it may start from one that
explains `fix_min_inlier_fraction_at_rest` when the fix of an earlier, separate window at rest
lies within `fix_inlier_threshold_m` of it (two draws of the same place agree; the NLOS of a
cluttered place keeps a share of the TDOA out, in every window alike).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from uwb_eskf.core.config import EskfConfig
from uwb_eskf.core.measurements import TdoaMeasurement
from uwb_eskf.core.multilateration import PositionFix, multilaterate

# Enough for three `fix_window_s` at any real TDOA rate (the disagreement test fixes a window
# 0.9 s back too); a fix keeps only its window's share.
_RECENT_TDOA_CAPACITY = 2048


class FixScheduler:
    def __init__(self, config: EskfConfig, anchor_position: dict[int, tuple[float, float, float]]) -> None:
        self._config = config
        self._anchor_position = anchor_position
        positions = np.array(list(anchor_position.values())).reshape(-1, 3)
        margin = config.workspace_margin_m
        self._workspace = (positions.min(axis=0) - margin, positions.max(axis=0) + margin)
        self._recent: deque[TdoaMeasurement] = deque(maxlen=_RECENT_TDOA_CAPACITY)
        self._next_fix_s = -math.inf
        self._last_candidate_m: np.ndarray | None = None  # where the last solve ended: the next one starts there
        self._rest_candidates: deque[tuple[float, np.ndarray]] = deque()  # (time s, position) while at rest

    def record(self, measurement: TdoaMeasurement) -> None:
        self._recent.append(measurement)

    def clear(self) -> None:
        self._recent.clear()
        self._next_fix_s = -math.inf
        self._last_candidate_m = None
        self._rest_candidates.clear()

    def postpone(self, time_s: float) -> None:
        """No fix before `fix_interval_s` from `time_s` (one was just tried)."""
        self._next_fix_s = time_s + self._config.fix_interval_s

    def due_fix(self, time_s: float, at_rest: bool = False) -> PositionFix | None:
        """A passing fix when one is due (at most every `fix_interval_s`), else None; `at_rest`:
        the vehicle's last IMU block was at rest."""
        if time_s < self._next_fix_s:
            return None
        self.postpone(time_s)
        fix, candidate = self.fix(time_s)
        if not at_rest:
            self._rest_candidates.clear()
            return fix
        return fix or self._confirmed_at_rest(time_s, candidate)

    def _confirmed_at_rest(self, time_s: float, candidate: PositionFix | None) -> PositionFix | None:
        """`candidate` when it explains enough for a vehicle at rest and an earlier window's
        candidate at rest, not overlapping its own, agrees with it."""
        config = self._config
        if (candidate is None or candidate.inlier_fraction < config.fix_min_inlier_fraction_at_rest
                or candidate.n_pairs < config.fix_min_pairs):
            return None
        earlier = [position for stamp_s, position in self._rest_candidates if stamp_s <= time_s - config.fix_window_s]
        self._rest_candidates.append((time_s, candidate.position_m))
        while len(self._rest_candidates) > 1 and self._rest_candidates[1][0] <= time_s - config.fix_window_s:
            self._rest_candidates.popleft()  # the newest of the separate windows is the one compared
        if earlier and np.linalg.norm(candidate.position_m - earlier[-1]) <= config.fix_inlier_threshold_m:
            return candidate
        return None

    def fix(self, time_s: float, near_m: np.ndarray | None = None,
            until_s: float = math.inf) -> tuple[PositionFix | None, PositionFix | None]:
        """(fix, candidate): the fix of the TDOA stamped from `fix_window_s` before `time_s`
        (up to `until_s`: an earlier window) when it passes, and the best candidate whether or
        not it passed (None when the window held too few measurements to solve). `near_m` (the
        tracked antenna position) is tried first and kept when it passes."""
        config = self._config
        horizon = time_s - config.fix_window_s
        window = [m for m in self._recent if horizon <= m.time_s <= until_s]
        if len({(m.anchor_a, m.anchor_b) for m in window}) < config.fix_min_pairs:
            return None, None  # no solve can pass with fewer distinct pairs
        anchor_a = np.array([self._anchor_position[m.anchor_a] for m in window])
        anchor_b = np.array([self._anchor_position[m.anchor_b] for m in window])
        pairs = np.array([(m.anchor_a, m.anchor_b) for m in window])
        measured = np.array([m.distance_diff_m for m in window])
        candidate = multilaterate(anchor_a, anchor_b, measured, pairs, *self._workspace,
                                  config.fix_inlier_threshold_m, config.tdoa_std_m,
                                  self._last_candidate_m if near_m is None else near_m,
                                  config.fix_min_inlier_fraction)
        if candidate is not None:
            self._last_candidate_m = candidate.position_m
        passed = (candidate is not None and candidate.inlier_fraction >= config.fix_min_inlier_fraction
                  and candidate.n_pairs >= config.fix_min_pairs)
        return (candidate if passed else None), candidate
