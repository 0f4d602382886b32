"""TDOA measurement variance: message, per-pair override, nominal pairs Γ, default."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

Pair = tuple[int, int]  # (reference anchor a, anchor b)


class TdoaNoiseModel:
    """Variance (m²) of one TDOA measurement, chosen in this order:

    1. the message's own variance when it is > 0 and finite;
    2. a per-pair standard deviation override;
    3. `outside_nominal_variance_m2` for pairs outside the nominal set Γ (out-of-sequence
       pairs in TDoA2, which the reference system inflated to 0.025 m²), when Γ is given;
    4. `default_std_m`².
    """

    def __init__(self, default_std_m: float, nominal_pairs: Iterable[Pair] = (),
                 outside_nominal_variance_m2: float | None = None,
                 pair_std_overrides_m: Mapping[Pair, float] | None = None) -> None:
        self.default_variance_m2 = default_std_m * default_std_m
        self.nominal_pairs = frozenset((int(a), int(b)) for a, b in nominal_pairs)
        self.outside_nominal_variance_m2 = outside_nominal_variance_m2
        self.pair_variance_m2 = {pair: std * std for pair, std in (pair_std_overrides_m or {}).items()}
        self._cache: dict[Pair, float] = {}

    def variance_m2(self, anchor_a: int, anchor_b: int, message_variance_m2: float = 0.0) -> float:
        if message_variance_m2 > 0.0 and math.isfinite(message_variance_m2):
            return message_variance_m2
        pair = (anchor_a, anchor_b)
        cached = self._cache.get(pair)
        if cached is None:
            cached = self._configured_variance_m2(pair)
            self._cache[pair] = cached
        return cached

    def _configured_variance_m2(self, pair: Pair) -> float:
        if pair in self.pair_variance_m2:
            return self.pair_variance_m2[pair]
        if self.nominal_pairs and self.outside_nominal_variance_m2 is not None and pair not in self.nominal_pairs:
            return self.outside_nominal_variance_m2
        return self.default_variance_m2

