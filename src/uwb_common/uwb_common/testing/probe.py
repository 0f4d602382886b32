"""A test-side rclpy node in its own context: subscribe, publish and spin until a condition."""

from __future__ import annotations

import time
import uuid
from collections.abc import Callable

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from uwb_common.core.ros_environment import require_loopback


class RosProbe:
    def __init__(self) -> None:
        require_loopback()
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = Node(f"test_probe_{uuid.uuid4().hex[:8]}", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, condition: Callable[[], bool], timeout_s: float, what: str = "condition") -> None:
        """Spin until `condition()` holds; AssertionError naming `what` after `timeout_s`."""
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.02)

    def spin_for(self, duration_s: float) -> None:
        deadline = time.monotonic() + duration_s
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)

    def collect(self, message_type, topic: str, qos, count: int, timeout_s: float) -> list:
        """Subscribe to `topic` and return the first `count` messages received."""
        received: list = []
        subscription = self.node.create_subscription(message_type, topic, received.append, qos)
        try:
            self.spin_until(lambda: len(received) >= count, timeout_s, f"{count} message(s) on {topic}")
        finally:
            self.node.destroy_subscription(subscription)
        return received[:count]

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
