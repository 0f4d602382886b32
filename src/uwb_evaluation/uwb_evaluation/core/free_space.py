"""The environment of a run recorded without a building model: free space around its anchors,
so that every link is line of sight and the bound is the LOS one."""

from __future__ import annotations

from uwb_common.core.anchors import AnchorConstellation
from uwb_placement.core.environment import Environment, parse_environment

# The room is the anchors' bounding box grown by this much: a constellation on one plane (all at
# one height) still makes a room, and a path just outside its hull still lies in free space.
MARGIN_M = 1.0


def free_space_around(anchors: AnchorConstellation) -> Environment:
    """No walls and no obstacles: one room holding the anchors, in their frame."""
    low_m = anchors.positions_m.min(axis=0) - MARGIN_M
    high_m = anchors.positions_m.max(axis=0) + MARGIN_M
    centre_m = anchors.positions_m.mean(axis=0)
    document = {
        "name": "free space around the anchors",
        "frame_id": anchors.frame_id,
        "rooms": [{"name": "around_anchors", "min": low_m.tolist(), "max": high_m.tolist()}],
        "samples": {"anchor_centre": {"kind": "points", "points": [centre_m.tolist()]}},
    }
    return parse_environment(document, f"free space around {anchors.source}")
