"""Test peer: republish every uwb_tdoa_msgs/Tdoa received on `tdoa_in` on `tdoa_out`.

Runs as its own process so that a test proves the message crosses a process boundary over
DDS. Prints "ready" once its endpoints exist; stops on SIGINT/SIGTERM like every node.
"""

import sys

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile

from uwb_common.core.ros_environment import require_loopback
from uwb_common.ros.node_main import spin_node
from uwb_tdoa_msgs.msg import Tdoa


def _make_echo_node() -> Node:
    node = rclpy.create_node("tdoa_echo")
    # Transient local: a subscriber matched a moment after an echo still receives it.
    echo_qos = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    publisher = node.create_publisher(Tdoa, "tdoa_out", echo_qos)
    node.create_subscription(Tdoa, "tdoa_in", publisher.publish, 100)
    return node


def main() -> int:
    require_loopback()
    return spin_node(_make_echo_node, start=lambda _node: print("ready", flush=True))


if __name__ == "__main__":
    sys.exit(main())
