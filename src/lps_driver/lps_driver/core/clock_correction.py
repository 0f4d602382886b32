"""Clock correction between the sniffer (tag) and one anchor, with a reliability check.

The correction is the ratio of tag ticks to anchor ticks over the interval between two
packets of that anchor. A candidate close to the current estimate (within
`ACCEPTED_NOISE`) is blended in and fills a small reliability bucket; one that is not
drains it, and once the bucket is empty a plausible candidate (within the configured
clock-offset range of 1) restarts the estimate. Only accepted samples are reliable, so a
TDOA is computed only when two consecutive intervals agree.
"""

from __future__ import annotations

ACCEPTED_NOISE = 0.03e-6  # relative: quantisation over ~20 ms intervals stays well inside
BLEND_WEIGHT_OF_CANDIDATE = 0.9
RELIABILITY_BUCKET_SIZE = 4


class ClockCorrection:
    def __init__(self, max_clock_offset_ppm: float) -> None:
        self._max_offset = max_clock_offset_ppm * 1e-6
        self.ratio = 1.0  # tag ticks per anchor tick
        self._bucket = 0

    @property
    def offset_ppm(self) -> float:
        """How much faster the tag's clock runs than the anchor's, in ppm."""
        return (self.ratio - 1.0) * 1e6

    def update(self, candidate: float) -> bool:
        """Offer a new ratio candidate; True when the sample is reliable."""
        if self._bucket > 0 and abs(candidate - self.ratio) < ACCEPTED_NOISE:
            self.ratio = (1.0 - BLEND_WEIGHT_OF_CANDIDATE) * self.ratio + BLEND_WEIGHT_OF_CANDIDATE * candidate
            self._bucket = min(self._bucket + 1, RELIABILITY_BUCKET_SIZE)
            return True
        if self._bucket > 0:
            self._bucket -= 1
        if self._bucket == 0 and abs(candidate - 1.0) <= self._max_offset:
            self.ratio = candidate
            self._bucket = 1
        return False
