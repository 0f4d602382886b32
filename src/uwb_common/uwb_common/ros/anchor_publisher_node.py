"""anchor_publisher: publish an anchor constellation file as AnchorArray and RViz markers.

Both topics are latched (transient local), so an estimator or RViz started later still
receives the constellation.
"""

from __future__ import annotations

from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from uwb_common.core.anchors import load_anchors
from uwb_common.core.parameter_spec import ParameterSpec
from uwb_common.ros.anchor_msgs import to_anchor_array, to_anchor_markers
from uwb_common.ros.node_main import spin_node
from uwb_common.ros.parameters import declare_parameters
from uwb_common.ros.paths import resolve_path
from uwb_common.ros.qos import LATCHED
from uwb_tdoa_msgs.msg import AnchorArray


def _non_empty_path(value: str) -> str | None:
    return None if value.strip() else "must name an anchor constellation YAML file"


PARAMETERS = (
    ParameterSpec(
        "anchors_file", "",
        "Anchor constellation YAML (frame_id + anchors with id and position in m): a path or package://pkg/path.",
        validator=_non_empty_path, read_only=True,
    ),
    ParameterSpec("marker_scale_m", 0.2, "Diameter of the anchor spheres in RViz (m).", float_range=(0.01, 2.0)),
)


class AnchorPublisherNode(Node):
    def __init__(self) -> None:
        super().__init__("anchor_publisher")
        parameters = declare_parameters(self, PARAMETERS)
        constellation = load_anchors(resolve_path(parameters["anchors_file"]))
        stamp = self.get_clock().now().to_msg()
        self._anchors_publisher = self.create_publisher(AnchorArray, "anchors", LATCHED)
        self._markers_publisher = self.create_publisher(MarkerArray, "anchor_markers", LATCHED)
        self._anchors_publisher.publish(to_anchor_array(constellation, stamp))
        self._markers_publisher.publish(to_anchor_markers(constellation, stamp, parameters["marker_scale_m"]))
        self.get_logger().info(
            f"publishing {len(constellation)} anchors in frame '{constellation.frame_id}' from {constellation.source}"
        )


def main(args: list[str] | None = None) -> int:
    return spin_node(AnchorPublisherNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
