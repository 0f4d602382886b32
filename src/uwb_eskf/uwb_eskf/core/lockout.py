"""Is the filter locked out? Blocks of TDOA updates that look wrong, and stretches unfused.

`LockoutMonitor` judges consecutive blocks of `lockout_window` updates; a block is suspect
when at least `lockout_rejection_fraction` of its updates were rejected (the gate shuts out
the data: the state may have drifted away from them) or when its median NIS exceeds
`lockout_median_nis` (χ²(1)'s median is 0.455). The median, not the mean, so a few gross
outliers do not condemn a block. A suspect block is a reason to check the state against a
fix, not proof that it is wrong. `FusionWatch` measures stretches without a fused TDOA.
"""

from __future__ import annotations

import statistics

from uwb_eskf.core.config import EskfConfig
from uwb_eskf.core.records import UnfusedStretch


class LockoutMonitor:
    def __init__(self, config: EskfConfig) -> None:
        self._window = config.lockout_window
        self._max_rejected_fraction = config.lockout_rejection_fraction
        self._max_median_nis = config.lockout_median_nis
        self.clear()

    def clear(self) -> None:
        self._rejected = 0
        self._nis: list[float] = []

    def add(self, nis: float, accepted: bool) -> str | None:
        """Record one update; at the end of a suspect block the cause in words, else None."""
        self._nis.append(nis)
        if not accepted:
            self._rejected += 1
        if len(self._nis) < self._window:
            return None
        rejected_fraction = self._rejected / len(self._nis)
        median_nis = statistics.median(self._nis)
        self.clear()
        if rejected_fraction >= self._max_rejected_fraction:
            return f"{rejected_fraction:.0%} of the last {self._window} TDOA rejected"
        if median_nis > self._max_median_nis:
            return f"median NIS {median_nis:.1f} over the last {self._window} TDOA"
        return None


MIN_PAIRS_FOR_A_FIX = 4  # fewer distinct pairs cannot locate the tag: not fusing them is no lock-out


class FusionWatch:
    """How long tracking has gone without a fused TDOA while TDOA of enough pairs arrived.

    `overdue` says when a stretch exceeds `max_unfused_s` with at least four distinct pairs
    heard (the estimator then recovers and starts a new stretch); `longest` keeps the longest
    such stretch for the report, with its cause.
    """

    def __init__(self, max_unfused_s: float) -> None:
        self._max_unfused_s = max_unfused_s
        self.longest: UnfusedStretch | None = None
        self.restart(None)

    def restart(self, time_s: float | None) -> None:
        """A new stretch starts at `time_s` (None: not tracking)."""
        self._since_s = time_s
        self._pairs: set[tuple[int, int]] = set()

    def fused(self, time_s: float) -> None:
        self.restart(time_s)

    def not_fused(self, time_s: float, pair: tuple[int, int], cause: str) -> bool:
        """Record a TDOA that was not fused; True when the stretch is overdue for a recovery."""
        if self._since_s is None:
            return False
        self._pairs.add(pair)
        duration_s = time_s - self._since_s
        if len(self._pairs) >= MIN_PAIRS_FOR_A_FIX and (self.longest is None or duration_s > self.longest.duration_s):
            self.longest = UnfusedStretch(self._since_s, duration_s, len(self._pairs), cause)
        return duration_s > self._max_unfused_s and len(self._pairs) >= MIN_PAIRS_FOR_A_FIX
