"""The environment's NLOS model as the radio emulator's tag-link error.

The same model the placement bound uses (`uwb_placement.core.links.tag_link_stats`): a
tag–anchor link that crosses obstructions is longer by the sum of their materials' excess
delays, noisier by their summed variances, and not heard at all when one of them blocks.

The DW1000's own noise is not here: the emulator adds it to every range
(`RadioScenario.noise_stddev_m`). `LOS_RANGE_NOISE_PER_TDOA_NOISE` converts: a TDOA is the
difference of two independent ranges, so σ_range = σ_TDOA/√2; with σ_TDOA the design's LOS
noise, the emulated LOS TDOAs carry exactly the noise the bound assumes.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from uwb_common.core.anchors import AnchorConstellation
from uwb_placement.core.environment import Environment
from uwb_placement.core.links import tag_link_stats

LOS_RANGE_NOISE_PER_TDOA_NOISE = 1.0 / math.sqrt(2.0)
CELL_M = 0.05  # tag positions are looked up on a grid this fine: one ray-cast per cell, not per packet


class NlosChannel:
    """Callable (anchor id, tag position m) -> (excess delay m, extra noise std m, blocked)."""

    def __init__(self, environment: Environment, anchors: AnchorConstellation, cell_m: float = CELL_M) -> None:
        self._environment = environment
        self._anchors_m = np.asarray(anchors.positions_m, float)
        self._column = {anchor_id: k for k, anchor_id in enumerate(anchors.ids)}
        self._cell_m = cell_m
        # A walker crosses ~25 cells a second; a few hundred cover the links' changes behind it.
        self._links_in_cell = functools.lru_cache(maxsize=512)(self._links_at_cell)

    def __call__(self, anchor_id: int, tag_position_m) -> tuple[float, float, bool]:
        cell = tuple(round(coordinate / self._cell_m) for coordinate in tag_position_m)
        delays_m, stds_m, blocked = self._links_in_cell(cell)
        k = self._column[anchor_id]
        return delays_m[k], stds_m[k], blocked[k]

    def _links_at_cell(self, cell: tuple[int, int, int]) -> tuple[list[float], list[float], list[bool]]:
        centre_m = np.array(cell, float)[None] * self._cell_m
        stats = tag_link_stats(self._environment, centre_m, self._anchors_m)
        return (stats.excess_delay_m[0].tolist(), np.sqrt(stats.variance_m2[0]).tolist(),
                stats.blocked[0].astype(bool).tolist())
