"""Two processes exchange uwb_tdoa_msgs/Tdoa over DDS, every field intact."""

from rclpy.qos import DurabilityPolicy, QoSProfile

from uwb_tdoa_msgs.msg import Tdoa

COUNT = 20


def make_tdoa(k: int) -> Tdoa:
    message = Tdoa(anchor_a=k % 8, anchor_b=(k + 1) % 8, distance_diff=-3.25 + 0.1 * k, variance=0.01 * k)
    message.header.stamp.sec = 1000 + k
    message.header.stamp.nanosec = 123_456_789
    message.header.frame_id = "map"
    return message


def test_tdoa_round_trip_through_another_process(tdoa_echo_peer, ros_probe):
    echoed: list[Tdoa] = []
    echo_qos = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    ros_probe.node.create_subscription(Tdoa, "tdoa_out", echoed.append, echo_qos)
    publisher = ros_probe.node.create_publisher(Tdoa, "tdoa_in", COUNT)
    ros_probe.spin_until(lambda: publisher.get_subscription_count() > 0, timeout_s=15, what="the echo peer")
    sent = [make_tdoa(k) for k in range(COUNT)]
    for message in sent:
        publisher.publish(message)
    ros_probe.spin_until(lambda: len(echoed) >= COUNT, timeout_s=10, what=f"{COUNT} echoed messages")
    assert echoed == sent
