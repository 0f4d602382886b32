"""NLOS statistics per obstacle material: what crossing an obstacle does to a radio link.

Each material has, for an anchor–tag link and for an anchor–anchor link, an excess delay
(metres, ≥ 0: the magnitude of the measured mean error) and a standard deviation (metres)
that adds to the measurement variance. A material may instead *block* links: the TDOA row
is then dropped.

Defaults are the UTIL identification measurements (errors after removing the LOS offset;
the sign in the data only says which anchor was obstructed, so the magnitude is used):

| material        | anchor–tag mean / std | anchor–anchor mean / std |
|-----------------|-----------------------|--------------------------|
| metal           | 0.375 / 0.353         | 0.018 / 0.119            |
| wood_shelf      | 0.191 / 0.136         | 0.016 / 0.051            |
| wooden_cabinet  | 0.101 / 0.123         | 0.025 / 0.053            |
| plastic         | 0.059 / 0.060         | 0.024 / 0.052            |
| cardboard, foam | 0.020 / 0.050         | 0.020 / 0.050            |

*(choice)* Not measured in UTIL, chosen here: `concrete_wall` (0.40 / 0.30 both links: a
heavier obstruction than metal furniture in delay spread, but it rarely blocks UWB
completely at room scale), `glass` (0.05 / 0.05), `wood` = `wooden_cabinet`. An
environment file may override any entry or add materials.

*(choice)* A link crossing several obstacles sums their excess delays and their variances.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass


@dataclass(frozen=True)
class LinkError:
    """Excess delay and extra standard deviation of one obstructed link (m)."""

    excess_delay_m: float
    std_m: float


@dataclass(frozen=True)
class Material:
    name: str
    tag_link: LinkError
    anchor_link: LinkError
    blocks: bool = False


def _material(name: str, tag: tuple[float, float], anchor: tuple[float, float], blocks: bool = False) -> Material:
    return Material(name, LinkError(*tag), LinkError(*anchor), blocks)


DEFAULT_MATERIALS: Mapping[str, Material] = {
    material.name: material
    for material in (
        _material("metal", (0.375, 0.353), (0.018, 0.119)),
        _material("wood_shelf", (0.191, 0.136), (0.016, 0.051)),
        _material("wooden_cabinet", (0.101, 0.123), (0.025, 0.053)),
        _material("wood", (0.101, 0.123), (0.025, 0.053)),
        _material("plastic", (0.059, 0.060), (0.024, 0.052)),
        _material("cardboard", (0.020, 0.050), (0.020, 0.050)),
        _material("foam", (0.020, 0.050), (0.020, 0.050)),
        _material("glass", (0.050, 0.050), (0.050, 0.050)),
        _material("concrete_wall", (0.400, 0.300), (0.400, 0.300)),
    )
}
