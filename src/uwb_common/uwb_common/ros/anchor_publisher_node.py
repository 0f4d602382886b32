"""anchor_publisher: publish an anchor constellation file as AnchorArray and RViz markers.

Both topics are latched (transient local), so an estimator or RViz started later still
receives the constellation. `marker_scale_m` may be set at runtime (`ros2 param set`): the
markers are published again at the new size.
"""

from __future__ import annotations

from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from uwb_common.core.anchors import load_anchors
from uwb_common.core.parameter_spec import ParameterSpec, not_empty
from uwb_common.ros.anchor_msgs import to_anchor_array, to_anchor_markers
from uwb_common.ros.node_main import spin_node
from uwb_common.ros.parameters import declare_parameters
from uwb_common.ros.paths import resolve_path
from uwb_common.ros.qos import LATCHED
from uwb_tdoa_msgs.msg import AnchorArray

PARAMETERS = (
    ParameterSpec(
        "anchors_file", "",
        "Anchor constellation YAML (frame_id + anchors with id and position in m): a path or package://pkg/path.",
        validator=not_empty("must name an anchor constellation YAML file"), read_only=True,
    ),
    ParameterSpec("marker_scale_m", 0.2, "Diameter of the anchor spheres in RViz (m).", float_range=(0.01, 2.0)),
)


class AnchorPublisherNode(Node):
    def __init__(self) -> None:
        super().__init__("anchor_publisher")
        parameters = declare_parameters(self, PARAMETERS)
        self._constellation = load_anchors(resolve_path(parameters["anchors_file"]))
        self._stamp = self.get_clock().now().to_msg()
        self._anchors_publisher = self.create_publisher(AnchorArray, "anchors", LATCHED)
        self._markers_publisher = self.create_publisher(MarkerArray, "anchor_markers", LATCHED)
        self._anchors_publisher.publish(to_anchor_array(self._constellation, self._stamp))
        self._publish_markers(parameters["marker_scale_m"])
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self.get_logger().info(
            f"publishing {len(self._constellation)} anchors in frame '{self._constellation.frame_id}' from "
            f"{self._constellation.source}"
        )

    def _publish_markers(self, scale_m: float) -> None:
        self._markers_publisher.publish(to_anchor_markers(self._constellation, self._stamp, scale_m))

    def _on_parameters_set(self, parameters) -> None:
        """After a validated change: a new marker size is published at once."""
        for parameter in parameters:
            if parameter.name == "marker_scale_m":
                self._publish_markers(parameter.value)


def main(args: list[str] | None = None) -> int:
    return spin_node(AnchorPublisherNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
