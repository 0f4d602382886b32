"""Test peer: republish every uwb_tdoa_msgs/Tdoa received on `tdoa_in` on `tdoa_out`.

Runs as its own process so that a test proves the message crosses a process boundary over
DDS. Prints "ready" once its endpoints exist.
"""

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, QoSProfile

from uwb_common.core.ros_environment import require_loopback
from uwb_tdoa_msgs.msg import Tdoa


def main() -> None:
    require_loopback()
    rclpy.init()
    node = rclpy.create_node("tdoa_echo")
    # Transient local: a subscriber matched a moment after an echo still receives it.
    echo_qos = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    publisher = node.create_publisher(Tdoa, "tdoa_out", echo_qos)
    node.create_subscription(Tdoa, "tdoa_in", publisher.publish, 100)
    print("ready", flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
