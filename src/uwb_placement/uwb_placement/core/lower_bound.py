"""A floor under the objective: no layout of M pairs on these mounting candidates does better.

At a point, a layout's J = Σ_pairs w h hᵀ has Tr J = Σ_pairs w ‖h‖² with ‖h‖² = ‖u_j − u_i‖² ≤ 4
and w = 1/(σ² + s_i² + s_j² + s_ij²) ≤ 1/(σ² + v₁ + v₂), v₁ ≤ v₂ the two smallest NLOS
variances of the candidates the point sees (blocked links give nothing). Since
Tr J⁻¹ ≥ 9 / Tr J (the harmonic mean of J's eigenvalues is at most their mean) and the bias
term is ≥ 0, √M(p) ≥ 1.5 √((σ² + v₁ + v₂) / M). Capped as the objective is and weighted as its
points are, these floors bound 𝓜 from below for every layout with M pairs, of any pair kind.

The floor is loose (every point may pick its own ideal pairs; the layout must serve them
all): it says how far the answer can be from the optimum at most, not how far it is. It
costs one sort of the candidates per point.
"""

from __future__ import annotations

import numpy as np

from uwb_placement.core.placement_model import PlacementModel


def layout_floor(model: PlacementModel, pair_count: int) -> float:
    """The least 𝓜 any layout of `pair_count` pairs could reach (m)."""
    tag = model.tag_links
    variance = np.sort(np.where(tag.blocked, np.inf, tag.variance_m2), axis=1)[:, :2]
    floors = 1.5 * np.sqrt((model.sigma_m**2 + variance.sum(axis=1)) / pair_count)
    return float(model.point_weights @ np.minimum(floors, model.cap_m))
