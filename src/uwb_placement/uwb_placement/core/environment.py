"""The building model: rooms, walls, obstacles, materials, mounting surfaces, sample sets.

```yaml
name: cafeteria_hallway
frame_id: map
materials:                  # optional: override defaults (materials.py) or add new ones
  metal: {tag_excess_delay_m: 0.375, tag_std_m: 0.353, anchor_excess_delay_m: 0.018,
          anchor_std_m: 0.119, blocks: false}
rooms:                      # free space: axis-aligned boxes; several rooms, several floors
  - {name: cafeteria, min: [0, 0, 0], max: [12, 10, 3]}
walls:                      # thin boxes along a line (or min/max like an obstacle)
  - {name: east_wall, from: [12.1, 0], to: [12.1, 4], z: [0, 3], thickness_m: 0.2,
     material: concrete_wall}
obstacles:                  # boxes: min/max, or center/size with an optional yaw_deg
  - {name: fridge, min: [1, 8, 0], max: [2, 9.5, 1.9], material: metal}
mounting:                   # where anchors may go
  - {name: boundary, kind: room_walls, room: cafeteria, z: [0.3, 2.8], spacing_m: 0.5,
     clearance_m: 0.1}      # kinds: room_walls, ceiling (grid), wall (from/to line)
samples:                    # kinds: points, trajectory, grid, union
  trajectory: {kind: trajectory, waypoints: [[6, 5, 1.2], [27, 5, 1.2]], spacing_m: 1.0}
  loop: {kind: trajectory, waypoints: [[2, 1.5, 1.2], [10, 1.5, 1.2]], spacing_m: 1.0}
  both: {kind: union, members: [trajectory, loop], weights: [2, 1]}   # weights optional (1 each)
default_samples: trajectory
```

Loading validates everything; an error names the file, the entry and the problem, e.g.
`env.yaml: obstacles[2] (fridge): unknown material 'steel' (known: concrete_wall, ...)`.
"""

from __future__ import annotations

import functools
import math
import pathlib
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from uwb_common.core.errors import ConfigurationError
from uwb_common.core.yaml_files import read_yaml_file
from uwb_placement.core.geometry import Box, BoxArrays, axis_aligned_contains
from uwb_placement.core.materials import DEFAULT_MATERIALS, LinkError, Material
from uwb_placement.core.samples import (
    GridSamples,
    PointSamples,
    SampleSelection,
    SampleSpec,
    TrajectorySamples,
    UnionSamples,
)

MOUNTING_KINDS = ("room_walls", "ceiling", "wall")
SAMPLE_KINDS = ("points", "trajectory", "grid", "union")
DEFAULT_WALL_MATERIAL = "concrete_wall"
_MATERIAL_KEYS = ("tag_excess_delay_m", "tag_std_m", "anchor_excess_delay_m", "anchor_std_m")


class EnvironmentFileError(ConfigurationError):
    """An environment file is missing, malformed or inconsistent."""


@dataclass(frozen=True)
class Room:
    name: str
    min_m: tuple[float, float, float]
    max_m: tuple[float, float, float]


@dataclass(frozen=True)
class MountingSurface:
    """Where anchors may go; `room` for room_walls/ceiling, `start_xy_m`/`end_xy_m` for wall.

    A ceiling has no z range: its candidates sit `clearance_m` below the room's top.
    """

    name: str
    kind: str
    z_range_m: tuple[float, float] | None
    spacing_m: float
    clearance_m: float
    room: str | None = None
    start_xy_m: tuple[float, float] | None = None
    end_xy_m: tuple[float, float] | None = None


@dataclass(frozen=True)
class Environment:
    name: str
    frame_id: str
    rooms: tuple[Room, ...]
    obstructions: tuple[Box, ...]  # walls and obstacles
    materials: Mapping[str, Material]
    mounting: tuple[MountingSurface, ...]
    sample_sets: Mapping[str, SampleSpec]
    default_samples: str
    source: str = "<memory>"

    @functools.cached_property
    def box_arrays(self) -> BoxArrays:
        return BoxArrays(self.obstructions)

    @functools.cached_property
    def room_corners_m(self) -> tuple[np.ndarray, np.ndarray]:
        """(R, 3) minimum and maximum corners of the rooms."""
        return (np.array([room.min_m for room in self.rooms], float),
                np.array([room.max_m for room in self.rooms], float))

    def room(self, name: str) -> Room:
        return next(room for room in self.rooms if room.name == name)

    def in_rooms(self, points_m: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        """(N,) bool: inside some room (grown by `margin_m`)."""
        return axis_aligned_contains(points_m, *self.room_corners_m, margin_m).any(axis=1)

    def free_space_mask(self, points_m: np.ndarray, clearance_m: float = 0.0) -> np.ndarray:
        """(N,) bool: inside a room and at least `clearance_m` away from every obstruction."""
        return self.in_rooms(points_m) & ~self.box_arrays.contains(points_m, clearance_m)

    def bounds_m(self) -> tuple[np.ndarray, np.ndarray]:
        low, high = self.room_corners_m
        return low.min(axis=0), high.max(axis=0)

    def samples(self, name: str | None = None) -> np.ndarray:
        """The points of sample set `name` (default: `default_samples`); a grid keeps free cells
        only, a union gives its members' points one after the other."""
        return self.selection(name).points_m

    def selection(self, spec: str | None = None) -> SampleSelection:
        """The sample sets a spec names, weighted: None or "" is `default_samples`; "name" one set
        (a union: its members); "a,b:2" several, each with a weight (default 1)."""
        entries = [_selection_entry(text, self.source) for text in (spec or self.default_samples).split(",")]
        if len(entries) == 1 and isinstance(self._sample_set(entries[0][0]), UnionSamples):
            union = self._sample_set(entries[0][0])
            entries = list(zip(union.members, union.weights, strict=True))
        names = [name for name, _ in entries]
        repeated = sorted({name for name in names if names.count(name) > 1})
        if repeated:
            raise EnvironmentFileError(f"{self.source}: sample set '{repeated[0]}' named twice in '{spec}'")
        if len(entries) > 1 and any(isinstance(self._sample_set(name), UnionSamples) for name in names):
            raise EnvironmentFileError(f"{self.source}: '{spec}': a union cannot be combined with other sets")
        total = sum(weight for _, weight in entries)
        return SampleSelection(tuple(names), tuple(weight / total for _, weight in entries),
                               tuple(self._points(self._sample_set(name)) for name in names))

    def _sample_set(self, name: str) -> SampleSpec:
        if name not in self.sample_sets:
            known = ", ".join(sorted(self.sample_sets))
            raise EnvironmentFileError(f"{self.source}: no sample set '{name}' (known: {known})")
        return self.sample_sets[name]

    def _points(self, spec: SampleSpec) -> np.ndarray:
        points = spec.points()
        return points[self.free_space_mask(points)] if isinstance(spec, GridSamples) else points


def _selection_entry(text: str, source: str) -> tuple[str, float]:
    """`name` or `name:weight` of a selection spec."""
    name, _, weight_text = text.strip().partition(":")
    if not name.strip():
        raise EnvironmentFileError(f"{source}: empty sample set name in a selection (expected name[:weight],...)")
    if not weight_text:
        return name.strip(), 1.0
    try:
        weight = float(weight_text)
    except ValueError:
        weight = math.nan
    if not (math.isfinite(weight) and weight > 0):
        raise EnvironmentFileError(f"{source}: weight of sample set '{name.strip()}' must be a finite number > 0, "
                                   f"got '{weight_text}'")
    return name.strip(), weight


def load_environment(path: str | pathlib.Path) -> Environment:
    """Read and validate an environment file."""
    return parse_environment(read_yaml_file(path, "environment file", EnvironmentFileError), str(path))


def parse_environment(data: object, source: str = "<memory>") -> Environment:
    """Validate the already-parsed YAML document of an environment file."""
    top = _mapping(data, source, required=("name", "rooms", "samples"),
                   optional=("frame_id", "materials", "walls", "obstacles", "mounting", "default_samples"))
    name = _string(top["name"], f"{source}: name")
    materials = _parse_materials(top.get("materials", {}), f"{source}: materials")
    rooms = tuple(_parse_room(entry, _where(source, "rooms", k, entry))
                  for k, entry in enumerate(_list(top["rooms"], f"{source}: rooms")))
    _reject_duplicate_names(rooms, source, "rooms")
    walls = tuple(_parse_box(entry, _where(source, "walls", k, entry), materials, is_wall=True)
                  for k, entry in enumerate(_list(top.get("walls", []), f"{source}: walls", allow_empty=True)))
    obstacles = tuple(_parse_box(entry, _where(source, "obstacles", k, entry), materials, is_wall=False)
                      for k, entry in enumerate(_list(top.get("obstacles", []), f"{source}: obstacles",
                                                      allow_empty=True)))
    rooms_by_name = {room.name: room for room in rooms}
    mounting = tuple(_parse_mounting(entry, _where(source, "mounting", k, entry), rooms_by_name)
                     for k, entry in enumerate(_list(top.get("mounting", []), f"{source}: mounting",
                                                     allow_empty=True)))
    for section, items in (("walls", walls), ("obstacles", obstacles), ("mounting", mounting)):
        _reject_duplicate_names(items, source, section)
    sample_entries = _mapping(top["samples"], f"{source}: samples")
    if not sample_entries:
        raise EnvironmentFileError(f"{source}: samples: needs at least one sample set")
    sample_sets = {str(key): _parse_samples(value, f"{source}: samples.{key}") for key, value in sample_entries.items()}
    default_samples = _string(top.get("default_samples", next(iter(sample_sets))), f"{source}: default_samples")
    if default_samples not in sample_sets:
        raise EnvironmentFileError(f"{source}: default_samples: no sample set '{default_samples}'")
    environment = Environment(
        name=name, frame_id=_string(top.get("frame_id", "map"), f"{source}: frame_id"), rooms=rooms,
        obstructions=walls + obstacles, materials=materials, mounting=mounting, sample_sets=sample_sets,
        default_samples=default_samples, source=source,
    )
    _check_sample_points_are_free(environment)
    return environment


def _parse_materials(data: object, where: str) -> dict[str, Material]:
    materials = dict(DEFAULT_MATERIALS)
    for name, entry in _mapping(data, where).items():
        here = f"{where}.{name}"
        base = materials.get(str(name))
        fields = _mapping(entry, here, required=() if base else _MATERIAL_KEYS, optional=(*_MATERIAL_KEYS, "blocks"))
        defaults = _material_values(base) if base else {}
        values = {key: _number(fields.get(key, defaults.get(key)), f"{here}.{key}", minimum=0.0)
                  for key in _MATERIAL_KEYS}
        blocks = fields.get("blocks", base.blocks if base else False)
        if not isinstance(blocks, bool):
            raise EnvironmentFileError(f"{here}.blocks: must be true or false, got {blocks!r}")
        materials[str(name)] = Material(
            str(name), LinkError(values["tag_excess_delay_m"], values["tag_std_m"]),
            LinkError(values["anchor_excess_delay_m"], values["anchor_std_m"]), blocks,
        )
    return materials


def _material_values(material: Material) -> dict[str, float]:
    values = (material.tag_link.excess_delay_m, material.tag_link.std_m,
              material.anchor_link.excess_delay_m, material.anchor_link.std_m)
    return dict(zip(_MATERIAL_KEYS, values, strict=True))


def _parse_room(entry: object, where: str) -> Room:
    fields = _mapping(entry, where, required=("name", "min", "max"), optional=())
    low, high = _vector(fields["min"], f"{where}: min", 3), _vector(fields["max"], f"{where}: max", 3)
    if not all(a < b for a, b in zip(low, high, strict=True)):
        raise EnvironmentFileError(f"{where}: min {list(low)} must be below max {list(high)} on every axis")
    return Room(_string(fields["name"], f"{where}: name"), low, high)


def _parse_box(entry: object, where: str, materials: Mapping[str, Material], is_wall: bool) -> Box:
    keys = ("name", "material", "min", "max", "center", "size", "yaw_deg")
    fields = _mapping(entry, where, required=("name",) if is_wall else ("name", "material"),
                      optional=(*keys, "from", "to", "z", "thickness_m") if is_wall else keys)
    name = _string(fields["name"], f"{where}: name")
    material = _string(fields.get("material", DEFAULT_WALL_MATERIAL), f"{where}: material")
    if material not in materials:
        raise EnvironmentFileError(f"{where}: unknown material '{material}' (known: {', '.join(sorted(materials))})")
    shapes = [shape for shape, keys in (("min/max", ("min", "max")), ("center/size", ("center", "size")),
                                         ("from/to", ("from", "to", "z", "thickness_m")))
              if any(key in fields for key in keys)]
    if len(shapes) != 1:
        expected = "from/to/z/thickness_m, min/max or center/size" if is_wall else "min/max or center/size"
        raise EnvironmentFileError(f"{where}: give exactly one shape: {expected}")
    shape = shapes[0]
    if shape == "min/max":
        low, high = _vector(fields.get("min"), f"{where}: min", 3), _vector(fields.get("max"), f"{where}: max", 3)
        if not all(a < b for a, b in zip(low, high, strict=True)):
            raise EnvironmentFileError(f"{where}: min {list(low)} must be below max {list(high)} on every axis")
        return Box.from_corners(name, low, high, material)
    if shape == "center/size":
        center = _vector(fields.get("center"), f"{where}: center", 3)
        size = _vector(fields.get("size"), f"{where}: size", 3, positive=True)
        yaw_deg = _number(fields.get("yaw_deg", 0.0), f"{where}: yaw_deg")
        return Box(name, center, tuple(s / 2 for s in size), math.radians(yaw_deg), material)
    start, end = _vector(fields.get("from"), f"{where}: from", 2), _vector(fields.get("to"), f"{where}: to", 2)
    z_low, z_high = _range(fields.get("z"), f"{where}: z")
    thickness = _number(fields.get("thickness_m"), f"{where}: thickness_m", minimum=0.0, exclusive=True)
    length = math.dist(start, end)
    if length == 0.0:
        raise EnvironmentFileError(f"{where}: 'from' and 'to' are the same point")
    center = ((start[0] + end[0]) / 2, (start[1] + end[1]) / 2, (z_low + z_high) / 2)
    yaw = math.atan2(end[1] - start[1], end[0] - start[0])
    return Box(name, center, (length / 2, thickness / 2, (z_high - z_low) / 2), yaw, material)


def _parse_mounting(entry: object, where: str, rooms_by_name: Mapping[str, Room]) -> MountingSurface:
    fields = _mapping(entry, where, required=("name", "kind", "spacing_m", "clearance_m"),
                      optional=("room", "z", "from", "to"))
    kind = fields["kind"]
    if kind not in MOUNTING_KINDS:
        raise EnvironmentFileError(f"{where}: kind must be one of {', '.join(MOUNTING_KINDS)}, got {kind!r}")
    spacing = _number(fields["spacing_m"], f"{where}: spacing_m", minimum=0.0, exclusive=True)
    clearance = _number(fields["clearance_m"], f"{where}: clearance_m", minimum=0.0)
    name = _string(fields["name"], f"{where}: name")
    if kind == "wall":
        start, end = _vector(fields.get("from"), f"{where}: from", 2), _vector(fields.get("to"), f"{where}: to", 2)
        if start == end:
            raise EnvironmentFileError(f"{where}: 'from' and 'to' are the same point")
        return MountingSurface(name, kind, _range(fields.get("z"), f"{where}: z"), spacing, clearance,
                               start_xy_m=start, end_xy_m=end)
    room = _string(fields.get("room"), f"{where}: room")
    if room not in rooms_by_name:
        raise EnvironmentFileError(f"{where}: unknown room '{room}' (rooms: {', '.join(sorted(rooms_by_name))})")
    if kind == "ceiling":
        if "z" in fields:
            raise EnvironmentFileError(f"{where}: a ceiling has no z range (it is the room's top minus clearance_m)")
        return MountingSurface(name, kind, None, spacing, clearance, room=room)
    z_range = _range(fields.get("z"), f"{where}: z")
    floor, top = rooms_by_name[room].min_m[2], rooms_by_name[room].max_m[2]
    if z_range[0] < floor or z_range[1] > top:
        raise EnvironmentFileError(f"{where}: z {list(z_range)} leaves room '{room}' ({floor} to {top} m high)")
    return MountingSurface(name, kind, z_range, spacing, clearance, room=room)


def _parse_samples(entry: object, where: str) -> SampleSpec:
    kind = _mapping(entry, where).get("kind")
    if kind == "points":
        fields = _mapping(entry, where, required=("kind", "points"))
        points = [_vector(point, f"{where}: points[{k}]", 3)
                  for k, point in enumerate(_list(fields["points"], f"{where}: points"))]
        return PointSamples(np.array(points, float))
    if kind == "trajectory":
        fields = _mapping(entry, where, required=("kind", "waypoints", "spacing_m"))
        waypoints = [_vector(point, f"{where}: waypoints[{k}]", 3)
                     for k, point in enumerate(_list(fields["waypoints"], f"{where}: waypoints"))]
        if len(waypoints) < 2:
            raise EnvironmentFileError(f"{where}: waypoints: a trajectory needs at least 2 waypoints")
        if all(point == waypoints[0] for point in waypoints):
            raise EnvironmentFileError(f"{where}: waypoints: all {len(waypoints)} are the same point (zero length)")
        spacing = _number(fields["spacing_m"], f"{where}: spacing_m", minimum=0.0, exclusive=True)
        return TrajectorySamples(np.array(waypoints, float), spacing)
    if kind == "grid":
        fields = _mapping(entry, where, required=("kind", "region", "height_m", "resolution_m"))
        region = _vector(fields["region"], f"{where}: region", 4)
        if not (region[0] < region[1] and region[2] < region[3]):
            raise EnvironmentFileError(f"{where}: region must be [x_min, x_max, y_min, y_max] with min < max")
        height = _number(fields["height_m"], f"{where}: height_m")
        resolution = _number(fields["resolution_m"], f"{where}: resolution_m", minimum=0.0, exclusive=True)
        try:
            return GridSamples(region, height, resolution)
        except ValueError as error:  # too many cells
            raise EnvironmentFileError(f"{where}: {error}") from None
    if kind == "union":
        fields = _mapping(entry, where, required=("kind", "members"), optional=("weights",))
        members = tuple(_string(name, f"{where}: members[{k}]")
                        for k, name in enumerate(_list(fields["members"], f"{where}: members")))
        weights = fields.get("weights", [1.0] * len(members))
        if not isinstance(weights, list) or len(weights) != len(members):
            raise EnvironmentFileError(f"{where}: weights: expected a list of {len(members)} numbers, one per member")
        return UnionSamples(members, tuple(_number(weight, f"{where}: weights[{k}]", minimum=0.0, exclusive=True)
                                           for k, weight in enumerate(weights)))
    raise EnvironmentFileError(f"{where}: kind must be one of {', '.join(SAMPLE_KINDS)}, got {kind!r}")


def _check_sample_points_are_free(environment: Environment) -> None:
    for name, spec in environment.sample_sets.items():
        if isinstance(spec, UnionSamples):
            _check_union(environment, name, spec)
            continue
        if isinstance(spec, GridSamples):
            if not environment.free_space_mask(spec.points()).any():
                raise EnvironmentFileError(f"{environment.source}: samples.{name}: no grid cell lies in free space")
            continue
        points = spec.points()
        inside_rooms = environment.in_rooms(points)
        inside_obstructions = environment.box_arrays.contains(points)
        for k in np.flatnonzero(~inside_rooms | inside_obstructions):
            problem = "is outside every room" if not inside_rooms[k] else "is inside an obstacle or wall"
            raise EnvironmentFileError(
                f"{environment.source}: samples.{name}: point {k} {np.round(points[k], 3).tolist()} {problem}"
            )


def _check_union(environment: Environment, name: str, union: UnionSamples) -> None:
    where = f"{environment.source}: samples.{name}"
    for k, member in enumerate(union.members):
        if member not in environment.sample_sets:
            raise EnvironmentFileError(f"{where}: members[{k}]: no sample set '{member}'")
        if isinstance(environment.sample_sets[member], UnionSamples):
            raise EnvironmentFileError(f"{where}: members[{k}]: '{member}' is a union itself")
        if member in union.members[:k]:
            raise EnvironmentFileError(f"{where}: members[{k}]: '{member}' is named twice")


def _where(source: str, section: str, index: int, entry: object) -> str:
    label = entry.get("name") if isinstance(entry, Mapping) else None
    return f"{source}: {section}[{index}]" + (f" ({label})" if isinstance(label, str) else "")


def _mapping(data: object, where: str, required: tuple[str, ...] = (), optional: tuple[str, ...] | None = None):
    if not isinstance(data, Mapping):
        raise EnvironmentFileError(f"{where}: expected a mapping")
    missing = [key for key in required if key not in data]
    if missing:
        raise EnvironmentFileError(f"{where}: missing '{missing[0]}'")
    if optional is not None:
        allowed = set(required) | set(optional)
        unknown = sorted(str(key) for key in data if key not in allowed)
        if unknown:
            raise EnvironmentFileError(
                f"{where}: unknown key(s) {', '.join(unknown)} (expected {', '.join(sorted(allowed))})"
            )
    return data


def _list(data: object, where: str, allow_empty: bool = False) -> list:
    if not isinstance(data, list) or (not data and not allow_empty):
        raise EnvironmentFileError(f"{where}: expected a {'' if allow_empty else 'non-empty '}list")
    return data


def _string(value: object, where: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise EnvironmentFileError(f"{where}: expected a non-empty string, got {value!r}")
    return value.strip()


def _number(value: object, where: str, minimum: float | None = None, exclusive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise EnvironmentFileError(f"{where}: expected a finite number, got {value!r}")
    if minimum is not None and (value <= minimum if exclusive else value < minimum):
        raise EnvironmentFileError(f"{where}: must be {'>' if exclusive else '≥'} {minimum}, got {value}")
    return float(value)


def _vector(value: object, where: str, length: int, positive: bool = False) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != length:
        raise EnvironmentFileError(f"{where}: expected a list of {length} numbers (metres), got {value!r}")
    return tuple(_number(v, where, minimum=0.0 if positive else None, exclusive=positive) for v in value)


def _range(value: object, where: str) -> tuple[float, float]:
    low, high = _vector(value, where, 2)
    if low > high:
        raise EnvironmentFileError(f"{where}: [low, high] with low ≤ high, got {[low, high]}")
    return low, high


def _reject_duplicate_names(items, source: str, section: str) -> None:
    seen: dict[str, int] = {}
    for index, item in enumerate(items):
        if item.name in seen:
            raise EnvironmentFileError(
                f"{source}: {section}[{index}]: duplicate name '{item.name}' (first in {section}[{seen[item.name]}])"
            )
        seen[item.name] = index
