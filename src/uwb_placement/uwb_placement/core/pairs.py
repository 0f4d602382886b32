"""Pair sets: which anchor pairs give TDOA measurements.

A pair (i, j) measures d_ij = ‖p − a_j‖ − ‖p − a_i‖ (i is the reference anchor).

- `disjoint`: ids ascending, (1st, 2nd), (3rd, 4th), … — the paper's multi-room design,
  every anchor in exactly one pair; needs an even number of anchors.
- `ring`: the TDoA2 ring, ids ascending, each with the next and the last with the first.
- `all`: every pair (TDoA3 hears them all).
- explicit: `"0-1,2-3"` (anchor ids).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

PAIR_SET_KINDS = ("disjoint", "ring", "all")


class PairSpecError(ValueError):
    """A pair set cannot be built for these anchors; the message says why."""


def pairs_for(spec: str, anchor_ids: Sequence[int]) -> list[tuple[int, int]]:
    """Anchor-id pairs for `spec` (a kind from PAIR_SET_KINDS or an explicit list)."""
    ids = sorted(anchor_ids)
    if spec == "disjoint":
        if len(ids) % 2:
            raise PairSpecError(f"disjoint pairs need an even number of anchors, got {len(ids)}")
        return list(zip(ids[0::2], ids[1::2], strict=True))
    if spec == "ring":
        if len(ids) < 2:
            raise PairSpecError("a ring needs at least 2 anchors")
        return [(ids[k], ids[(k + 1) % len(ids)]) for k in range(len(ids))] if len(ids) > 2 else [(ids[0], ids[1])]
    if spec == "all":
        return list(itertools.combinations(ids, 2))
    return _parse_explicit(spec, set(ids))


def _parse_explicit(spec: str, known_ids: set[int]) -> list[tuple[int, int]]:
    pairs: list[tuple[int, int]] = []
    for item in spec.split(","):
        first, separator, second = item.strip().partition("-")
        if not separator or not first.strip().isdigit() or not second.strip().isdigit():
            raise PairSpecError(
                f"pair '{item.strip()}' in '{spec}': expected {', '.join(PAIR_SET_KINDS)} or a list like 0-1,2-3"
            )
        pair = (int(first), int(second))
        if pair[0] == pair[1]:
            raise PairSpecError(f"pair '{item.strip()}' pairs anchor {pair[0]} with itself")
        unknown = [anchor_id for anchor_id in pair if anchor_id not in known_ids]
        if unknown:
            raise PairSpecError(f"pair '{item.strip()}' names anchor {unknown[0]}, which is not in the constellation")
        if pair in pairs or pair[::-1] in pairs:
            raise PairSpecError(f"pair '{item.strip()}' is listed twice")
        pairs.append(pair)
    return pairs


def pair_indices(pairs: Sequence[tuple[int, int]], anchor_ids: Sequence[int]) -> np.ndarray:
    """(M, 2) rows into the anchor array for the id pairs."""
    row_of = {anchor_id: row for row, anchor_id in enumerate(anchor_ids)}
    return np.array([(row_of[i], row_of[j]) for i, j in pairs], int).reshape(-1, 2)
