"""The anchor constellation file: one YAML format used by every package.

```
frame_id: map
anchors:
  - id: 0
    position: [x, y, z]     # metres, antenna centre
```

Ids are the anchors' on-air ids (uint8 in the interfaces). Loading validates everything and
names the file and entry of the first problem, so a typo never becomes a silent wrong
position.
"""

from __future__ import annotations

import math
import pathlib
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from uwb_common.core.errors import ConfigurationError
from uwb_common.core.yaml_files import read_yaml_file

MAX_ANCHOR_ID = 255
_TOP_LEVEL_KEYS = {"frame_id", "anchors"}
_ENTRY_KEYS = {"id", "position"}


class AnchorFileError(ConfigurationError):
    """An anchor constellation file is missing, malformed or inconsistent."""


@dataclass(frozen=True)
class AnchorConstellation:
    """Anchor ids and antenna positions (metres) in one frame."""

    frame_id: str
    ids: tuple[int, ...]
    positions_m: np.ndarray  # (n, 3), read-only, row k belongs to ids[k]
    source: str = "<memory>"
    _index: dict[int, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        positions = np.array(self.positions_m, dtype=float).reshape(-1, 3)
        positions.setflags(write=False)
        object.__setattr__(self, "positions_m", positions)
        object.__setattr__(self, "ids", tuple(int(i) for i in self.ids))
        object.__setattr__(self, "_index", {anchor_id: k for k, anchor_id in enumerate(self.ids)})
        if len(self.ids) != len(positions):
            raise ValueError(f"{self.source}: {len(self.ids)} anchor ids for {len(positions)} positions")
        if len(self._index) != len(self.ids):
            repeated = sorted({anchor_id for anchor_id in self.ids if self.ids.count(anchor_id) > 1})
            raise ValueError(f"{self.source}: anchor id(s) {', '.join(map(str, repeated))} given more than once")

    def __len__(self) -> int:
        return len(self.ids)

    def __contains__(self, anchor_id: object) -> bool:
        return anchor_id in self._index

    def index_of(self, anchor_id: int) -> int:
        """Row of `anchor_id` in `positions_m`; KeyError names the unknown id."""
        try:
            return self._index[anchor_id]
        except KeyError:
            raise KeyError(f"anchor {anchor_id} is not in {self.source}") from None

    def position_m(self, anchor_id: int) -> np.ndarray:
        return self.positions_m[self.index_of(anchor_id)]


def load_anchors(path: str | pathlib.Path) -> AnchorConstellation:
    """Read and validate an anchor constellation file."""
    return parse_anchors(read_yaml_file(path, "anchor file", AnchorFileError), str(path))


def parse_anchors(data: object, source: str = "<memory>") -> AnchorConstellation:
    """Validate the already-parsed YAML document of an anchor file."""
    if not isinstance(data, Mapping):
        raise AnchorFileError(f"{source}: expected a mapping with 'frame_id' and 'anchors'")
    _reject_unknown_keys(data, _TOP_LEVEL_KEYS, source)
    frame_id = data.get("frame_id")
    if not isinstance(frame_id, str) or not frame_id.strip():
        raise AnchorFileError(f"{source}: 'frame_id' must be a non-empty string")
    entries = data.get("anchors")
    if not isinstance(entries, list) or not entries:
        raise AnchorFileError(f"{source}: 'anchors' must be a non-empty list")

    ids: list[int] = []
    positions: list[list[float]] = []
    first_entry_of: dict[int, int] = {}
    for number, entry in enumerate(entries):
        where = f"{source}: anchors[{number}]"
        anchor_id, position = _parse_entry(entry, where)
        if anchor_id in first_entry_of:
            raise AnchorFileError(
                f"{where}: duplicate id {anchor_id} (first defined in anchors[{first_entry_of[anchor_id]}])"
            )
        first_entry_of[anchor_id] = number
        ids.append(anchor_id)
        positions.append(position)
    return AnchorConstellation(frame_id.strip(), tuple(ids), np.array(positions), source)


def anchors_yaml(constellation: AnchorConstellation, comment: str = "") -> str:
    """`constellation` in the shared format (readable by `load_anchors`), as text."""
    lines = [f"# {line}" for line in comment.splitlines()]
    lines.append(f"frame_id: {constellation.frame_id}")
    lines.append("anchors:")
    for anchor_id, (x, y, z) in zip(constellation.ids, constellation.positions_m, strict=True):
        lines.append(f"  - id: {anchor_id}")
        lines.append(f"    position: [{x:.4f}, {y:.4f}, {z:.4f}]")
    return "\n".join(lines) + "\n"


def dump_anchors(constellation: AnchorConstellation, path: str | pathlib.Path, comment: str = "") -> None:
    """Write `constellation` in the shared format (readable by `load_anchors`)."""
    pathlib.Path(path).write_text(anchors_yaml(constellation, comment))


def _parse_entry(entry: object, where: str) -> tuple[int, list[float]]:
    if not isinstance(entry, Mapping):
        raise AnchorFileError(f"{where}: expected a mapping with 'id' and 'position'")
    _reject_unknown_keys(entry, _ENTRY_KEYS, where)
    missing = sorted(_ENTRY_KEYS - entry.keys())
    if missing:
        raise AnchorFileError(f"{where}: missing '{missing[0]}'")
    anchor_id = entry["id"]
    if isinstance(anchor_id, bool) or not isinstance(anchor_id, int) or not 0 <= anchor_id <= MAX_ANCHOR_ID:
        raise AnchorFileError(f"{where}: 'id' must be an integer in 0..{MAX_ANCHOR_ID}, got {anchor_id!r}")
    position = entry["position"]
    if not isinstance(position, list) or len(position) != 3:
        raise AnchorFileError(f"{where} (id {anchor_id}): 'position' must be a list [x, y, z] in metres")
    for axis, value in zip("xyz", position, strict=True):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise AnchorFileError(f"{where} (id {anchor_id}): position {axis} must be a finite number, got {value!r}")
    return anchor_id, [float(value) for value in position]


def _reject_unknown_keys(mapping: Mapping, allowed: set[str], where: str) -> None:
    unknown = sorted(str(key) for key in mapping.keys() - allowed)
    if unknown:
        raise AnchorFileError(f"{where}: unknown key(s) {', '.join(unknown)} (expected {', '.join(sorted(allowed))})")
