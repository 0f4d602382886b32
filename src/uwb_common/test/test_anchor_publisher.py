"""anchor_publisher as an installed executable, over DDS, with a params file."""

import numpy as np
from visualization_msgs.msg import MarkerArray

from uwb_common.core.anchors import load_anchors
from uwb_common.ros.anchor_msgs import from_anchor_array
from uwb_common.ros.qos import LATCHED
from uwb_tdoa_msgs.msg import AnchorArray


def test_shipped_config_publishes_the_util_constellation_latched(launch_node, ros_probe, config_dir):
    node = launch_node("uwb_common", "anchor_publisher", params_files=[config_dir / "anchor_publisher.yaml"])
    node.wait_for_output("publishing 8 anchors")
    # Subscribing only after publication proves the topic is latched.
    message = ros_probe.collect(AnchorArray, "anchors", LATCHED, count=1, timeout_s=10)[0]
    received = from_anchor_array(message)
    expected = load_anchors(config_dir / "anchors" / "util_0426.yaml")
    assert (received.frame_id, received.ids) == (expected.frame_id, expected.ids)
    np.testing.assert_allclose(received.positions_m, expected.positions_m)


def test_markers_hold_a_sphere_and_a_label_per_anchor(launch_node, ros_probe, config_dir):
    launch_node("uwb_common", "anchor_publisher", params_files=[config_dir / "anchor_publisher.yaml"])
    markers = ros_probe.collect(MarkerArray, "anchor_markers", LATCHED, count=1, timeout_s=10)[0].markers
    assert len(markers) == 16
    assert sorted(marker.text for marker in markers if marker.text) == [str(i) for i in range(8)]


def test_bad_anchor_file_exits_with_a_message_naming_file_and_entry(launch_node, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("frame_id: map\nanchors:\n  - {id: 0, position: [0, .nan, 0]}\n")
    node = launch_node("uwb_common", "anchor_publisher", parameters={"anchors_file": str(bad)})
    assert node.wait(timeout_s=15) == 2
    assert "bad.yaml: anchors[0] (id 0): position y must be a finite number" in node.output()


def test_unknown_package_in_anchor_path_is_reported(launch_node):
    node = launch_node("uwb_common", "anchor_publisher", parameters={"anchors_file": "package://no_such_pkg/a.yaml"})
    assert node.wait(timeout_s=15) == 2
    assert "package 'no_such_pkg' is not installed" in node.output()
