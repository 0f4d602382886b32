"""Is the filter locked out? Judged over consecutive blocks of `lockout_window` TDOA updates.

A block is bad when at least `lockout_rejection_fraction` of its updates were rejected (the
gate shuts out the data: the state has drifted away from them) or when its median NIS
exceeds `lockout_median_nis` (χ²(1)'s median is 0.455: the state or its covariance is
wrong). The median, not the mean, so a few gross outliers do not condemn a block.
"""

from __future__ import annotations

import statistics

from uwb_eskf.core.config import EskfConfig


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
        """Record one update; at the end of a bad block, the cause in words, else None."""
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
