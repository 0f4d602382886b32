"""Per-link NLOS statistics: which obstructions a radio link crosses and what that costs.

A link is the segment between its two ends (anchor–tag or anchor–anchor). Its excess delay
and extra variance are the sums over the obstructions it crosses of the material's values
for that link kind; it is blocked when any crossed material blocks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uwb_placement.core.environment import Environment


@dataclass(frozen=True)
class LinkStats:
    """Arrays of one shape: excess delay (m), extra variance (m²), blocked flag."""

    excess_delay_m: np.ndarray
    variance_m2: np.ndarray
    blocked: np.ndarray

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.excess_delay_m, self.variance_m2, self.blocked


def _material_columns(environment: Environment, anchor_link: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    materials = [environment.materials[box.material] for box in environment.obstructions]
    errors = [material.anchor_link if anchor_link else material.tag_link for material in materials]
    delays = np.array([error.excess_delay_m for error in errors], np.float32)
    variances = np.array([error.std_m**2 for error in errors], np.float32)
    blocks = np.array([material.blocks for material in materials], np.float32)
    return delays, variances, blocks


def segment_stats(environment: Environment, starts_m: np.ndarray, ends_m: np.ndarray, anchor_link: bool) -> LinkStats:
    """Statistics of the segments starts_m[s] → ends_m[s] ((S, 3) each), shape (S,)."""
    count = len(starts_m)
    if not environment.obstructions:
        return LinkStats(np.zeros(count), np.zeros(count), np.zeros(count, bool))
    hits = environment.box_arrays.segments_hit(starts_m, ends_m).astype(np.float32)
    delays, variances, blocks = _material_columns(environment, anchor_link)
    return LinkStats((hits @ delays).astype(float), (hits @ variances).astype(float), (hits @ blocks) > 0)


def tag_link_stats(environment: Environment, points_m: np.ndarray, anchors_m: np.ndarray) -> LinkStats:
    """Anchor–tag links for every (point, anchor), shape (N, K)."""
    points, anchors = np.asarray(points_m, float), np.asarray(anchors_m, float)
    shape = (len(points), len(anchors))
    starts = np.broadcast_to(anchors[None], (*shape, 3)).reshape(-1, 3)
    ends = np.broadcast_to(points[:, None], (*shape, 3)).reshape(-1, 3)
    stats = segment_stats(environment, starts, ends, anchor_link=False)
    return LinkStats(*(array.reshape(shape) for array in stats.arrays()))


def anchor_link_stats(environment: Environment, anchors_m: np.ndarray) -> LinkStats:
    """Anchor–anchor links for every pair, shape (K, K), symmetric (each segment tested once)."""
    anchors = np.asarray(anchors_m, float)
    first, second = np.triu_indices(len(anchors), k=1)
    stats = segment_stats(environment, anchors[first], anchors[second], anchor_link=True)
    arrays = []
    for values, dtype in zip(stats.arrays(), (float, float, bool), strict=True):
        full = np.zeros((len(anchors), len(anchors)), dtype)
        full[first, second] = values
        full[second, first] = values
        arrays.append(full)
    return LinkStats(*arrays)
