"""RMSE-bound heatmaps: a grid at one height, as data and as a PNG.

Cells are `resolution_m` squares over a region (default: the rooms' extent); the value of a
cell is √M at its centre. Cells outside every room or inside an obstacle are masked (NaN);
unobservable cells are +inf and drawn in their own colour. The PNG is drawn with
matplotlib's object API on the Agg canvas, so no display and no pyplot state is needed.
"""

from __future__ import annotations

import pathlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from uwb_placement.core.bound import evaluate_bound
from uwb_placement.core.environment import Environment
from uwb_placement.core.samples import GridSamples

UNOBSERVABLE_COLOUR = "#d62728"


@dataclass(frozen=True)
class Heatmap:
    """√M per cell, row-major (y rows, x columns); NaN masked, inf unobservable."""

    origin_xy_m: tuple[float, float]  # corner of cell (0, 0)
    resolution_m: float
    height_m: float
    rmse_m: np.ndarray  # (rows, columns)

    @property
    def rows(self) -> int:
        return self.rmse_m.shape[0]

    @property
    def columns(self) -> int:
        return self.rmse_m.shape[1]

    def extent_m(self) -> tuple[float, float, float, float]:
        x0, y0 = self.origin_xy_m
        return x0, x0 + self.columns * self.resolution_m, y0, y0 + self.rows * self.resolution_m

    def summary(self) -> dict:
        free = self.rmse_m[~np.isnan(self.rmse_m)]
        observable = free[np.isfinite(free)]
        return {
            "cells": int(self.rmse_m.size),
            "free_cells": int(free.size),
            "unobservable_cells": int(np.isinf(free).sum()),
            "mean_rmse_m": float(observable.mean()) if observable.size else None,
        }


def heatmap_grid(environment: Environment, height_m: float, resolution_m: float,
                 region_m: Sequence[float] | None = None) -> GridSamples:
    """The heatmap's cells: `region_m` = (x_min, x_max, y_min, y_max), by default the rooms' extent."""
    if region_m is None:
        low, high = environment.bounds_m()
        region_m = (low[0], high[0], low[1], high[1])
    return GridSamples(tuple(float(v) for v in region_m), height_m, resolution_m)


def compute_heatmap(environment: Environment, anchors_m: np.ndarray, pairs: np.ndarray, sigma_m: float,
                    height_m: float, resolution_m: float, region_m: Sequence[float] | None = None,
                    uniform: bool = False) -> Heatmap:
    """The bound over a grid at `height_m`; `region_m` = (x_min, x_max, y_min, y_max).

    `uniform`: the uniform CRB instead of the default bound (see bound.py).
    """
    grid = heatmap_grid(environment, height_m, resolution_m, region_m)
    xs, ys = grid.axes()
    points = grid.points()
    free = environment.free_space_mask(points)
    values = np.full(len(points), np.nan)
    values[free] = evaluate_bound(environment, points[free], anchors_m, pairs, sigma_m, uniform).rmse_m
    x_min, _, y_min, _ = grid.region_m
    return Heatmap((x_min, y_min), resolution_m, height_m, values.reshape(len(ys), len(xs)))


def render_heatmap_png(heatmap: Heatmap, environment: Environment, anchors_m: np.ndarray, anchor_ids: Sequence[int],
                       pairs: np.ndarray, path: str | pathlib.Path, title: str = "") -> None:
    """Draw the heatmap with obstructions, anchors, pairs and a colour bar in metres."""
    values = np.ma.masked_invalid(heatmap.rmse_m)
    observable = heatmap.rmse_m[np.isfinite(heatmap.rmse_m)]
    top = float(np.percentile(observable, 98)) if observable.size else 1.0
    width_m, depth_m = heatmap.columns * heatmap.resolution_m, heatmap.rows * heatmap.resolution_m
    figure = Figure(figsize=(min(16.0, 2.0 + 0.55 * width_m), min(10.0, 1.5 + 0.55 * depth_m)), dpi=100)
    axes = figure.add_subplot()
    image = axes.imshow(values, origin="lower", extent=heatmap.extent_m(), cmap="viridis", vmin=0.0, vmax=top,
                        interpolation="nearest")
    figure.colorbar(image, ax=axes, label="RMSE bound √M (m)")
    unobservable = np.ma.masked_where(~np.isinf(heatmap.rmse_m), np.ones_like(heatmap.rmse_m))
    axes.imshow(unobservable, origin="lower", extent=heatmap.extent_m(), cmap=ListedColormap([UNOBSERVABLE_COLOUR]),
                interpolation="nearest")
    for box in environment.obstructions:
        reaches_height = abs(heatmap.height_m - box.center_m[2]) <= box.half_extents_m[2]
        (x, y, _), (hx, hy, _) = box.center_m, box.half_extents_m
        axes.add_patch(Rectangle((x - hx, y - hy), 2 * hx, 2 * hy, angle=np.degrees(box.yaw_rad),
                                 rotation_point="center", facecolor="0.35" if reaches_height else "none",
                                 edgecolor="0.2", hatch=None if reaches_height else "//", linewidth=0.8))
    anchors = np.asarray(anchors_m, float).reshape(-1, 3)
    for i, j in np.asarray(pairs, int).reshape(-1, 2):
        axes.plot(anchors[[i, j], 0], anchors[[i, j], 1], color="white", linewidth=0.8, alpha=0.8)
    axes.scatter(anchors[:, 0], anchors[:, 1], c="orange", edgecolors="black", s=40, zorder=3)
    for anchor_id, (x, y, z) in zip(anchor_ids, anchors, strict=True):
        axes.annotate(f"{anchor_id} ({z:.1f} m)", (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7,
                      color="black", zorder=4)
    axes.set_xlabel("x (m)")
    axes.set_ylabel("y (m)")
    axes.set_aspect("equal")
    axes.set_title(title or f"{environment.name}: RMSE bound at z = {heatmap.height_m:.2f} m\n"
                            f"red: unobservable, blank: outside the rooms or inside an obstacle", fontsize=9)
    figure.savefig(path, bbox_inches="tight")

