"""Conversions between AnchorConstellation and its messages."""

from __future__ import annotations

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from uwb_common.core.anchors import AnchorConstellation
from uwb_tdoa_msgs.msg import Anchor, AnchorArray


def to_anchor_array(constellation: AnchorConstellation, stamp: Time) -> AnchorArray:
    return AnchorArray(
        header=Header(stamp=stamp, frame_id=constellation.frame_id),
        anchors=[
            Anchor(id=anchor_id, position=Point(x=float(x), y=float(y), z=float(z)))
            for anchor_id, (x, y, z) in zip(constellation.ids, constellation.positions_m, strict=True)
        ],
    )


def from_anchor_array(message: AnchorArray, source: str = "AnchorArray") -> AnchorConstellation:
    return AnchorConstellation(
        frame_id=message.header.frame_id,
        ids=tuple(anchor.id for anchor in message.anchors),
        positions_m=[(a.position.x, a.position.y, a.position.z) for a in message.anchors],
        source=source,
    )


def to_anchor_markers(constellation: AnchorConstellation, stamp: Time, scale_m: float) -> MarkerArray:
    """One sphere and one id label per anchor, for RViz."""
    header = Header(stamp=stamp, frame_id=constellation.frame_id)
    markers = []
    for anchor_id, (x, y, z) in zip(constellation.ids, constellation.positions_m, strict=True):
        position = Point(x=float(x), y=float(y), z=float(z))
        sphere = Marker(header=header, ns="anchors", id=anchor_id, type=Marker.SPHERE, action=Marker.ADD)
        sphere.pose.position = position
        sphere.pose.orientation.w = 1.0
        sphere.scale.x = sphere.scale.y = sphere.scale.z = scale_m
        sphere.color = ColorRGBA(r=1.0, g=0.45, b=0.0, a=1.0)
        label = Marker(header=header, ns="anchor_ids", id=anchor_id, type=Marker.TEXT_VIEW_FACING, action=Marker.ADD)
        label.pose.position = Point(x=position.x, y=position.y, z=position.z + 1.5 * scale_m)
        label.pose.orientation.w = 1.0
        label.scale.z = scale_m
        label.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
        label.text = str(anchor_id)
        markers.extend((sphere, label))
    return MarkerArray(markers=markers)
