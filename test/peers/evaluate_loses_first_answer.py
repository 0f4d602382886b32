"""Test peer: an `evaluate_placement` service whose first request is never answered, as when
Fast DDS drops an answer sent before the server discovered the client; the next requests are
answered at once (a bound of 0.5 m over one point).

Runs as its own process; prints "ready" once its service exists; stops on SIGINT/SIGTERM.
"""

import sys

import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.task import Future

from uwb_common.core.ros_environment import require_loopback
from uwb_common.ros.node_main import spin_node
from uwb_tdoa_msgs.srv import EvaluatePlacement


def _make_node() -> Node:
    node = rclpy.create_node("evaluate_loses_first_answer")
    requests = []

    async def answer(request, response):
        requests.append(request)
        if len(requests) == 1:
            await Future()  # never done: the executor sends no response for it
        response.success, response.rmse, response.mean_rmse, response.max_rmse = True, [0.5], 0.5, 0.5
        return response

    # Reentrant: the unanswered request's callback never ends, and must not hold the next ones.
    node.create_service(EvaluatePlacement, "evaluate_placement", answer, callback_group=ReentrantCallbackGroup())
    return node


def main() -> int:
    require_loopback()
    return spin_node(_make_node, start=lambda _node: print("ready", flush=True))


if __name__ == "__main__":
    sys.exit(main())
