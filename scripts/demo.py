"""Demo: start the anchor publisher node from its config and read the constellation back
over DDS from this process (loopback only, private domain)."""

import pathlib
import sys
import tempfile

from uwb_common.core.ros_environment import enforce_loopback_environment
from uwb_common.ros.anchor_msgs import from_anchor_array
from uwb_common.ros.qos import LATCHED
from uwb_common.testing import NodeProcess, RosProbe
from uwb_tdoa_msgs.msg import AnchorArray

ROOT = pathlib.Path(__file__).resolve().parents[1]


def main() -> int:
    domain_id = enforce_loopback_environment()  # before rclpy.init() reads it

    with tempfile.TemporaryDirectory() as scratch:
        node = NodeProcess(
            "uwb_common", "anchor_publisher", pathlib.Path(scratch) / "anchor_publisher.log",
            params_files=[ROOT / "config" / "anchor_publisher.yaml"],
        )
        probe = RosProbe()
        try:
            message = probe.collect(AnchorArray, "anchors", LATCHED, count=1, timeout_s=15)[0]
        finally:
            probe.close()
            node.stop()
    constellation = from_anchor_array(message)
    print(f"ROS_DOMAIN_ID={domain_id}: received {len(constellation)} anchors in frame '{constellation.frame_id}'")
    for anchor_id, (x, y, z) in zip(constellation.ids, constellation.positions_m, strict=True):
        print(f"  anchor {anchor_id}: x={x:8.4f} y={y:8.4f} z={z:8.4f} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
