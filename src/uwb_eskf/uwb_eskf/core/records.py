"""What the estimator reports about itself: innovations, recoveries and input counts."""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from typing import NamedTuple


class Innovation(NamedTuple):
    """One TDOA update, fused or not: innovation r (m), its prior variance S (m²) and the
    robust weight it was fused with (1: full, 0: rejected)."""

    time_s: float
    anchor_a: int
    anchor_b: int
    innovation_m: float
    innovation_variance_m2: float
    weight: float

    @property
    def accepted(self) -> bool:
        return self.weight > 0.0

    @property
    def nis(self) -> float:
        """Normalised innovation squared r²/S, χ²(1) for a consistent filter."""
        return self.innovation_m * self.innovation_m / self.innovation_variance_m2

    @property
    def mahalanobis_distance(self) -> float:
        """|r|/√S, what `tdoa_rejection_threshold` is compared with."""
        return math.sqrt(self.nis)


@dataclass(frozen=True)
class RecoveryEvent:
    """A change of the state the data did not make: a recovery, a reset or a set pose."""

    time_s: float
    cause: str
    action: str


@dataclass(frozen=True)
class UnfusedStretch:
    """Time in tracking without a fused TDOA while TDOA from `pairs` distinct pairs arrived."""

    start_s: float
    duration_s: float
    pairs: int
    cause: str


@dataclass
class Counters:
    imu: int = 0
    imu_non_finite: int = 0
    imu_duplicate_stamp: int = 0
    imu_backwards_stamp: int = 0
    imu_gaps: int = 0
    imu_time_jumps: int = 0
    zero_velocity_updates: int = 0
    tdoa: int = 0
    tdoa_non_finite: int = 0
    tdoa_same_anchor: int = 0
    tdoa_duplicate: int = 0
    tdoa_stale: int = 0
    tdoa_ahead_of_imu: int = 0
    tdoa_before_tracking: int = 0
    # Either stream delivered further apart than history_length_s: StampOrder's count, which
    # MeasurementRunner.counters() fills in (0 in the estimator's own).
    out_of_stamp_order: int = 0
    tdoa_accepted: int = 0  # fused, at any weight
    tdoa_full_weight: int = 0
    tdoa_rejected: int = 0
    tdoa_unknown_anchor: Counter = field(default_factory=Counter)  # by anchor id
    pair_accepted: Counter = field(default_factory=Counter)  # by (a, b)
    pair_rejected: Counter = field(default_factory=Counter)

    def skipped(self) -> dict:
        """Input counted and not used, by reason (unknown anchors by id)."""
        return {
            "imu_non_finite": self.imu_non_finite,
            "imu_duplicate_stamp": self.imu_duplicate_stamp,
            "imu_backwards_stamp": self.imu_backwards_stamp,
            "tdoa_non_finite": self.tdoa_non_finite,
            "tdoa_same_anchor": self.tdoa_same_anchor,
            "tdoa_duplicate": self.tdoa_duplicate,
            "tdoa_stale": self.tdoa_stale,
            "tdoa_ahead_of_imu": self.tdoa_ahead_of_imu,
            "tdoa_before_tracking": self.tdoa_before_tracking,
            "tdoa_unknown_anchor": {str(anchor): n for anchor, n in sorted(self.tdoa_unknown_anchor.items())},
        }
