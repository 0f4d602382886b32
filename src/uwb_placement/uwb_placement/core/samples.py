"""Sample sets: the points where the bound is evaluated and the objective averaged.

Three kinds: explicit points, a trajectory (a polyline sampled every `spacing_m` from its
first waypoint, its last waypoint always included), and a region grid at one height
(cell centres every `resolution_m`; cells outside the rooms or inside obstacles are left
out by the environment, see `Environment.free_space_mask`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PointSamples:
    points_m: np.ndarray  # (N, 3)

    def points(self) -> np.ndarray:
        return np.asarray(self.points_m, float).reshape(-1, 3)


@dataclass(frozen=True)
class TrajectorySamples:
    waypoints_m: np.ndarray  # (W, 3), W ≥ 2
    spacing_m: float

    def points(self) -> np.ndarray:
        waypoints = np.asarray(self.waypoints_m, float).reshape(-1, 3)
        leg_lengths = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
        arc_at_waypoint = np.concatenate(([0.0], np.cumsum(leg_lengths)))
        total = arc_at_waypoint[-1]
        arcs = np.arange(0.0, total, self.spacing_m)
        if total - arcs[-1] > 1e-9 * max(total, 1.0):
            arcs = np.append(arcs, total)
        return np.stack([np.interp(arcs, arc_at_waypoint, waypoints[:, axis]) for axis in range(3)], axis=1)


# A larger grid is a typo in the resolution, not a floor plan: refuse it before allocating.
MAX_GRID_CELLS = 1_000_000  # 100 m × 100 m at 0.1 m


@dataclass(frozen=True)
class GridSamples:
    region_m: tuple[float, float, float, float]  # x_min, x_max, y_min, y_max
    height_m: float
    resolution_m: float

    def __post_init__(self) -> None:
        x_min, x_max, y_min, y_max = self.region_m
        # In floats first: a span that overflows to inf (a 1e308 m region, a 5e-324 m cell)
        # would otherwise crash int() in shape() instead of being refused here.
        if not math.isfinite((x_max - x_min) / self.resolution_m * ((y_max - y_min) / self.resolution_m)):
            raise ValueError(f"a grid over x {x_min:g}..{x_max:g} m, y {y_min:g}..{y_max:g} m at "
                             f"{self.resolution_m:g} m has more than {MAX_GRID_CELLS} cells; use a coarser "
                             "resolution or a smaller region")
        rows, columns = self.shape()
        if rows * columns > MAX_GRID_CELLS:
            raise ValueError(f"a {columns} × {rows} grid at {self.resolution_m} m has more than "
                             f"{MAX_GRID_CELLS} cells; use a coarser resolution or a smaller region")

    def shape(self) -> tuple[int, int]:
        """(rows, columns): whole cells along y and x, at least one each."""
        x_min, x_max, y_min, y_max = self.region_m
        columns = max(1, int(np.floor((x_max - x_min) / self.resolution_m + 1e-9)))
        rows = max(1, int(np.floor((y_max - y_min) / self.resolution_m + 1e-9)))
        return rows, columns

    def axes(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell-centre x and y coordinates."""
        x_min, _, y_min, _ = self.region_m
        rows, columns = self.shape()
        xs = x_min + (np.arange(columns) + 0.5) * self.resolution_m
        ys = y_min + (np.arange(rows) + 0.5) * self.resolution_m
        return xs, ys

    def points(self) -> np.ndarray:
        """All cell centres, row-major (y outer, x inner), shape (rows·columns, 3)."""
        xs, ys = self.axes()
        grid_x, grid_y = np.meshgrid(xs, ys)
        return np.stack((grid_x.ravel(), grid_y.ravel(), np.full(grid_x.size, self.height_m)), axis=1)


SampleSpec = PointSamples | TrajectorySamples | GridSamples
