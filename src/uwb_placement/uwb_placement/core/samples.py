"""Sample sets: the points where the bound is evaluated and the objective averaged.

Three kinds of points: explicit points, a trajectory (a polyline sampled every `spacing_m`
from its first waypoint, its last waypoint always included), and a region grid at one height
(cell centres every `resolution_m`; cells outside the rooms or inside obstacles are left
out by the environment, see `Environment.free_space_mask`). A fourth kind, `union`, names
other sets with a weight each: a design for several routes or regions.

A `SampleSelection` is what an objective averages over: one set, or several weighted ones
(a union, or a spec like `trajectory,cafeteria_loop:2`). *(choice)* A set's weight is its
share of the objective, spread evenly over its points: a short route counts as much as a
long one of the same weight, and a region grid's many cells do not drown a route.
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


@dataclass(frozen=True)
class UnionSamples:
    members: tuple[str, ...]  # names of other (non-union) sample sets
    weights: tuple[float, ...]  # > 0, one per member


SampleSpec = PointSamples | TrajectorySamples | GridSamples | UnionSamples


@dataclass(frozen=True)
class SampleSelection:
    """The points of one or several sample sets, each set with its share of the objective."""

    names: tuple[str, ...]
    weights: tuple[float, ...]  # shares, summing to 1
    points_per_set: tuple[np.ndarray, ...]  # (N_k, 3) each

    @property
    def points_m(self) -> np.ndarray:
        """(N, 3): every set's points, one set after the other."""
        return np.concatenate(self.points_per_set).reshape(-1, 3)

    def point_weights(self) -> np.ndarray:
        """(N,) summing to 1: each set's share spread evenly over its points."""
        return np.concatenate([np.full(len(points), weight / len(points))
                               for weight, points in zip(self.weights, self.points_per_set, strict=True)])

    def per_set(self, values: np.ndarray) -> list[np.ndarray]:
        """`values` (N, ...) over `points_m`, split into the sets' parts."""
        return np.split(np.asarray(values), np.cumsum([len(p) for p in self.points_per_set])[:-1])

    def describe(self) -> str:
        if len(self.names) == 1:
            return self.names[0]
        return ", ".join(f"{name} ×{weight:.3g}" for name, weight in zip(self.names, self.weights, strict=True))
