"""Mounting candidates: the mounting surfaces discretised into points where an anchor may go.

*(choice)* Discretisation:
- `room_walls`: the four sides of a room, `clearance_m` inside it, every `spacing_m` along
  each side and in height between the surface's z range (both ends included).
- `ceiling`: a grid every `spacing_m` at `clearance_m` below the room's top.
- `wall`: points every `spacing_m` along the from→to line, between its z range.
Where two rooms touch there is an opening, not a wall: a room_walls or ceiling candidate is
dropped when the point just beyond its room's boundary lies in another room. (Rooms
separated by a wall leave the wall's thickness between them.) Every candidate must lie
in a room and at least its surface's clearance away from every wall and obstacle.

The trivial baseline layout ("corners and midpoints") takes every room's corners, then
every room's side midpoints, alternating between the lowest and highest mounting height,
each snapped to the nearest unused candidate.
"""

from __future__ import annotations

import numpy as np

from uwb_placement.core.environment import Environment, EnvironmentFileError, MountingSurface

# How far beyond a room's boundary to look for an adjoining room (less than any wall).
_OPENING_PROBE_M = 0.02
_CLEARANCE_TOLERANCE_M = 1e-4


def _levels(low: float, high: float, spacing_m: float) -> np.ndarray:
    count = int(np.ceil((high - low) / spacing_m - 1e-9)) + 1
    return np.linspace(low, high, count) if high > low else np.array([low])


def _room_wall_candidates(environment: Environment, surface: MountingSurface) -> np.ndarray:
    room = environment.room(surface.room)
    low, high = np.array(room.min_m) + surface.clearance_m, np.array(room.max_m) - surface.clearance_m
    heights = _levels(*surface.z_range_m, surface.spacing_m)
    xs, ys = _levels(low[0], high[0], surface.spacing_m), _levels(low[1], high[1], surface.spacing_m)
    sides = [  # (xy points along the side, outward normal)
        (np.stack((xs, np.full_like(xs, low[1])), 1), (0.0, -1.0)),
        (np.stack((xs, np.full_like(xs, high[1])), 1), (0.0, 1.0)),
        (np.stack((np.full_like(ys, low[0]), ys), 1), (-1.0, 0.0)),
        (np.stack((np.full_like(ys, high[0]), ys), 1), (1.0, 0.0)),
    ]
    kept = []
    for xy, normal in sides:
        points = np.array([(x, y, z) for x, y in xy for z in heights])
        probe = points + (surface.clearance_m + _OPENING_PROBE_M) * np.array((*normal, 0.0))
        kept.append(points[~environment.in_rooms(probe)])
    return np.concatenate(kept)


def _ceiling_candidates(environment: Environment, surface: MountingSurface) -> np.ndarray:
    room = environment.room(surface.room)
    low, high = np.array(room.min_m) + surface.clearance_m, np.array(room.max_m) - surface.clearance_m
    grid_x, grid_y = np.meshgrid(_levels(low[0], high[0], surface.spacing_m),
                                 _levels(low[1], high[1], surface.spacing_m))
    points = np.stack((grid_x.ravel(), grid_y.ravel(), np.full(grid_x.size, high[2])), axis=1)
    probe = points + np.array((0.0, 0.0, surface.clearance_m + _OPENING_PROBE_M))
    return points[~environment.in_rooms(probe)]


def _wall_line_candidates(surface: MountingSurface) -> np.ndarray:
    start, end = np.array(surface.start_xy_m), np.array(surface.end_xy_m)
    fractions = _levels(0.0, 1.0, surface.spacing_m / np.linalg.norm(end - start))
    heights = _levels(*surface.z_range_m, surface.spacing_m)
    return np.array([(*(start + f * (end - start)), z) for f in fractions for z in heights])


def mounting_candidates(environment: Environment) -> np.ndarray:
    """(C, 3) distinct candidate anchor positions over every mounting surface.

    A surface that leaves no candidate is a modelling mistake and is refused by name.
    """
    if not environment.mounting:
        raise EnvironmentFileError(f"{environment.source}: mounting: no mounting surface, so no anchor position")
    chunks = []
    for surface in environment.mounting:
        if surface.kind == "room_walls":
            points = _room_wall_candidates(environment, surface)
        elif surface.kind == "ceiling":
            points = _ceiling_candidates(environment, surface)
        else:
            points = _wall_line_candidates(surface)
        # Touching the clearance distance is allowed; the tolerance absorbs float32 rounding.
        free = environment.in_rooms(points, 1e-9) & ~environment.box_arrays.contains(
            points, max(surface.clearance_m - _CLEARANCE_TOLERANCE_M, 0.0))
        if not free.any():
            raise EnvironmentFileError(
                f"{environment.source}: mounting surface '{surface.name}' leaves no candidate anchor position "
                f"(every point is outside the rooms, in an opening or within {surface.clearance_m} m of an obstruction)"
            )
        chunks.append(points[free])
    return np.unique(np.round(np.concatenate(chunks), 6), axis=0)


def corner_midpoint_capacity(environment: Environment) -> int:
    """The most anchors `corner_midpoint_layout` places: each room's 4 corners and 4 midpoints, twice."""
    return 16 * len(environment.rooms)


def corner_midpoint_layout(environment: Environment, candidates_m: np.ndarray, count: int) -> np.ndarray:
    """Candidate rows of the trivial layout: room corners and side midpoints, heights alternating."""
    heights = [surface.z_range_m for surface in environment.mounting if surface.z_range_m is not None]
    z_low = min((low for low, _ in heights), default=float(candidates_m[:, 2].min()))
    z_high = max((high for _, high in heights), default=float(candidates_m[:, 2].max()))
    corners, midpoints = [], []
    for room in environment.rooms:
        (x0, y0, _), (x1, y1, _) = room.min_m, room.max_m
        corners += [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        midpoints += [((x0 + x1) / 2, y0), (x1, (y0 + y1) / 2), ((x0 + x1) / 2, y1), (x0, (y0 + y1) / 2)]
    # Every room's corners first, then the midpoints; a second round swaps the heights.
    targets = [(x, y, z_high if (k + round_number) % 2 else z_low)
               for round_number in range(2) for k, (x, y) in enumerate(corners + midpoints)]
    chosen: list[int] = []
    for target in targets[:count]:
        distances = np.linalg.norm(candidates_m - np.array(target), axis=1)
        distances[chosen] = np.inf
        chosen.append(int(np.argmin(distances)))
    if len(chosen) < count:
        raise ValueError(f"the trivial layout has {len(chosen)} positions, fewer than the {count} anchors asked for")
    return np.array(chosen)
