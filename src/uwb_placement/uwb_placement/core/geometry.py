"""Boxes and the vectorised segment–box (slab) test behind every LOS/NLOS decision.

Obstacles and walls are boxes: a centre, half extents and a yaw about z (walls are thin
oriented boxes, floor slabs flat ones). A radio link is the segment between its two ends;
it is NLOS for a box when the segment meets the box (touching counts; a segment that only
grazes a face exactly is treated as missing it).

The test runs one box at a time over all segments at once, in float32: for 25 k points ×
16 anchors × 20 boxes that is 8 M tests in a few hundred milliseconds, and memory stays
at one (segments,) array per axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Box:
    """An obstacle or wall: centre and half extents in metres, yaw about z in radians."""

    name: str
    center_m: tuple[float, float, float]
    half_extents_m: tuple[float, float, float]
    yaw_rad: float
    material: str

    @classmethod
    def from_corners(cls, name: str, min_m, max_m, material: str) -> Box:
        low, high = np.asarray(min_m, float), np.asarray(max_m, float)
        return cls(name, tuple((low + high) / 2), tuple((high - low) / 2), 0.0, material)


class BoxArrays:
    """Boxes as arrays, ready for the vectorised tests."""

    def __init__(self, boxes: tuple[Box, ...] | list[Box]) -> None:
        self.boxes = tuple(boxes)
        self.centers = np.array([box.center_m for box in self.boxes], np.float32).reshape(-1, 3)
        self.half_extents = np.array([box.half_extents_m for box in self.boxes], np.float32).reshape(-1, 3)
        yaw = np.array([box.yaw_rad for box in self.boxes], float)
        self.cos_yaw = np.cos(yaw).astype(np.float32)
        self.sin_yaw = np.sin(yaw).astype(np.float32)
        self.rotated = np.abs(yaw) > 1e-12

    def __len__(self) -> int:
        return len(self.boxes)

    def _to_box_frame(self, points: np.ndarray, index: int, is_direction: bool = False) -> np.ndarray:
        """Coordinates of `points` (S, 3) in box `index`'s frame (a direction is not shifted)."""
        local = points if is_direction else points - self.centers[index]
        if not self.rotated[index]:
            return local
        c, s = self.cos_yaw[index], self.sin_yaw[index]
        x, y = local[:, 0], local[:, 1]
        return np.stack((c * x + s * y, -s * x + c * y, local[:, 2]), axis=1)

    def segments_hit(self, starts_m: np.ndarray, ends_m: np.ndarray) -> np.ndarray:
        """(S, B) bool: segment s meets box b. `starts_m`, `ends_m`: (S, 3)."""
        starts = np.asarray(starts_m, np.float32).reshape(-1, 3)
        directions = np.asarray(ends_m, np.float32).reshape(-1, 3) - starts
        hits = np.zeros((len(starts), len(self)), bool)
        with np.errstate(divide="ignore", invalid="ignore"):
            inverse_directions = np.float32(1.0) / directions
            for index in range(len(self)):
                local_start = self._to_box_frame(starts, index)
                local_inverse = (
                    np.float32(1.0) / self._to_box_frame(directions, index, is_direction=True)
                    if self.rotated[index] else inverse_directions
                )
                t_enter = np.zeros(len(starts), np.float32)
                t_exit = np.ones(len(starts), np.float32)
                for axis in range(3):
                    half = self.half_extents[index, axis]
                    t_low = (-half - local_start[:, axis]) * local_inverse[:, axis]
                    t_high = (half - local_start[:, axis]) * local_inverse[:, axis]
                    t_enter = np.maximum(t_enter, np.minimum(t_low, t_high))
                    t_exit = np.minimum(t_exit, np.maximum(t_low, t_high))
                hits[:, index] = t_enter <= t_exit
        return hits

    def contains(self, points_m: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        """(N,) bool: the point lies inside some box grown by `margin_m` on every side."""
        points = np.asarray(points_m, np.float32).reshape(-1, 3)
        inside = np.zeros(len(points), bool)
        for index in range(len(self)):
            local = np.abs(self._to_box_frame(points, index))
            inside |= np.all(local <= self.half_extents[index] + np.float32(margin_m), axis=1)
        return inside


def axis_aligned_contains(points_m: np.ndarray, min_m: np.ndarray, max_m: np.ndarray, margin_m: float = 0.0):
    """(N, R) bool: point n lies in axis-aligned box r ([R, 3] corners) grown by `margin_m`."""
    points = np.asarray(points_m, float).reshape(-1, 1, 3)
    return np.all((points >= min_m[None] - margin_m) & (points <= max_m[None] + margin_m), axis=2)
