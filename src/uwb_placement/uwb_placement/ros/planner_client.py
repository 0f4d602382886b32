"""placement_client: how a path planner asks `placement_node` for a bound or a layout.

    placement_client evaluate --environment cafeteria_hallway --anchors anchors.yaml --pairs disjoint
    placement_client optimize --environment cafeteria_hallway --target 0.20 --output anchors.yaml

`evaluate` calls the `evaluate_placement` service (the bound of a given layout along the
environment's default sample set); `optimize` sends an `optimize_placement` goal, prints its
feedback, and writes the layout it returns as an anchors file the driver and the ESKF read.
Ctrl-C (or SIGTERM) cancels the goal on the server before the client exits (status 130).
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import time

import rclpy
from action_msgs.msg import GoalStatus
from geometry_msgs.msg import Point
from rclpy.action import ActionClient
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from uwb_common.core.anchors import AnchorConstellation, anchors_yaml, load_anchors
from uwb_common.core.arguments import path_argument, positive_duration, positive_number
from uwb_common.core.errors import ConfigurationError
from uwb_common.core.exit_codes import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_USAGE
from uwb_common.core.output_files import check_writable, write_text_atomically
from uwb_tdoa_msgs.action import OptimizePlacement
from uwb_tdoa_msgs.msg import Anchor
from uwb_tdoa_msgs.srv import EvaluatePlacement

_SPIN_S = 0.1
_CANCEL_WAIT_S = 1.5  # the server answers a cancel within a fraction of a second


class Interrupted(Exception):  # noqa: N818 - a request to stop, not an error
    """Ctrl-C or SIGTERM while waiting."""


class PlannerClient:
    """What a planner node holds: a service client, an action client, and a way to wait on them."""

    def __init__(self, node: Node, timeout_s: float) -> None:
        self.node, self.timeout_s = node, timeout_s
        self.interrupted = False
        self.evaluate_client = node.create_client(EvaluatePlacement, "evaluate_placement")
        self.optimize_client = ActionClient(node, OptimizePlacement, "optimize_placement")

    def wait_for(self, done, what: str, timeout_s: float | None = None) -> None:
        """Spin until done(); TimeoutError after timeout_s (None: the client's timeout), Interrupted on a signal."""
        limit_s = self.timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + limit_s
        while not done():
            if self.interrupted:
                raise Interrupted
            if time.monotonic() > deadline:
                raise TimeoutError(f"no answer from {what} within {limit_s:g} s")
            rclpy.spin_once(self.node, timeout_sec=_SPIN_S)

    def evaluate(self, request: EvaluatePlacement.Request) -> EvaluatePlacement.Response:
        """The node's answer, within ten times the client's timeout. The request is sent again
        each `timeout_s` without one: Fast DDS drops an answer that the node sends before it has
        discovered this client (it waits 100 ms for that), which a loaded machine can make late."""
        self.wait_for(self.evaluate_client.service_is_ready, "evaluate_placement (is placement_node running?)")
        calls: list = []
        resend_at_s = -math.inf

        def answered() -> bool:
            nonlocal resend_at_s
            if any(call.done() for call in calls):
                return True
            if time.monotonic() >= resend_at_s:
                calls.append(self.evaluate_client.call_async(request))
                resend_at_s = time.monotonic() + self.timeout_s
            return False

        self.wait_for(answered, "evaluate_placement", timeout_s=self.timeout_s * 10)
        return next(call.result() for call in calls if call.done())

    def optimize(self, goal: OptimizePlacement.Goal, max_wait_s: float) -> OptimizePlacement.Result:
        self.wait_for(self.optimize_client.server_is_ready, "optimize_placement (is placement_node running?)")
        sent = self.optimize_client.send_goal_async(goal, feedback_callback=self._print_feedback)
        self.wait_for(sent.done, "optimize_placement")
        handle = sent.result()
        if not handle.accepted:
            raise RuntimeError("the goal was rejected (another optimization is running)")
        result = handle.get_result_async()
        try:
            self.wait_for(result.done, "the optimization", timeout_s=max_wait_s)
        except (Interrupted, TimeoutError):
            cancel = handle.cancel_goal_async()
            deadline = time.monotonic() + _CANCEL_WAIT_S
            while not cancel.done() and time.monotonic() < deadline:
                rclpy.spin_once(self.node, timeout_sec=_SPIN_S)
            raise
        if result.result().status != GoalStatus.STATUS_SUCCEEDED:
            raise RuntimeError(result.result().result.message or "the optimization did not succeed")
        return result.result().result

    @staticmethod
    def _print_feedback(message) -> None:
        feedback = message.feedback  # its stage names the anchor count and the start
        best = "" if math.isinf(feedback.best_mean_rmse) else f", best so far {feedback.best_mean_rmse:.3f} m"
        print(f"  {feedback.stage}{best} (≤ {feedback.estimated_remaining_s:.0f} s left)", flush=True)


def anchor_messages(constellation: AnchorConstellation) -> list[Anchor]:
    return [Anchor(id=anchor_id, position=Point(x=x, y=y, z=z))
            for anchor_id, (x, y, z) in zip(constellation.ids, constellation.positions_m.tolist(), strict=True)]


def run_evaluate(client: PlannerClient, arguments: argparse.Namespace) -> int:
    request = EvaluatePlacement.Request(environment=arguments.environment,
                                        anchors=anchor_messages(load_anchors(arguments.anchors)),
                                        pairs=arguments.pairs, sigma=arguments.sigma)
    response = client.evaluate(request)
    if not response.success:
        print(f"placement_client: {response.message}", file=sys.stderr)
        return EXIT_FAILED
    print(f"mean bound {response.mean_rmse:.3f} m, max {response.max_rmse:.3f} m over {len(response.rmse)} points"
          f" ({response.unobservable_points} unobservable)")
    return 0


def run_optimize(client: PlannerClient, arguments: argparse.Namespace) -> int:
    goal = OptimizePlacement.Goal(environment=arguments.environment, target_rmse=arguments.target,
                                  max_anchors=arguments.max_anchors, seed=arguments.seed)
    result = client.optimize(goal, arguments.max_wait_s)
    constellation = AnchorConstellation(
        frame_id=result.anchors.header.frame_id, ids=tuple(a.id for a in result.anchors.anchors),
        positions_m=[(a.position.x, a.position.y, a.position.z) for a in result.anchors.anchors],
        source="optimize_placement")
    pairs = ", ".join(f"{a}-{b}" for a, b in zip(result.pair_first, result.pair_second, strict=True))
    print(f"{len(constellation.ids)} anchors, pairs {pairs}: mean bound {result.mean_rmse:.3f} m "
          f"({'meets' if result.target_met else 'misses'} the {arguments.target:.2f} m target)")
    if arguments.output is not None:
        write_text_atomically(arguments.output, anchors_yaml(
            constellation, f"optimize_placement in {arguments.environment}: pairs {pairs}"))
        print(f"anchors written to {arguments.output}")
    return 0


def parse_arguments(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="placement_client", description=__doc__.split("\n\n")[0])
    parser.add_argument("--timeout-s", type=positive_duration, default=10.0, help="how long to wait for placement_node")
    commands = parser.add_subparsers(dest="command", required=True)
    evaluate = commands.add_parser("evaluate", help="the bound of a layout")
    evaluate.add_argument("--environment", required=True, help="a name, path or package:// of an environment")
    evaluate.add_argument("--anchors", required=True, type=path_argument, help="anchors YAML")
    evaluate.add_argument("--pairs", default="disjoint", help="disjoint | ring | all | 0-1,2-3")
    evaluate.add_argument("--sigma", type=positive_number, default=0.1, help="LOS TDOA noise std (m)")
    optimize = commands.add_parser("optimize", help="a layout for a target mean bound")
    optimize.add_argument("--environment", required=True, help="a name, path or package:// of an environment")
    optimize.add_argument("--target", type=positive_number, default=0.2, help="target mean bound (m)")
    optimize.add_argument("--max-anchors", type=int, choices=range(4, 256), default=16, metavar="4..255")
    optimize.add_argument("--seed", type=int, default=0)
    optimize.add_argument("--output", type=path_argument, help="write the layout here (anchors YAML)")
    optimize.add_argument("--max-wait-s", type=positive_duration, default=900.0, help="cancel the goal after this long")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_arguments = argv[argv.index("--ros-args"):] if "--ros-args" in argv else []
    arguments = parse_arguments(argv[:len(argv) - len(ros_arguments)])
    try:
        if arguments.command == "evaluate":
            load_anchors(arguments.anchors)  # a bad file is the user's, before any DDS
        elif arguments.output is not None:
            check_writable(arguments.output, "--output")
    except ConfigurationError as error:
        print(f"placement_client: {error}", file=sys.stderr)
        return EXIT_USAGE
    # Own signal handling: rclpy's would shut the context down before the goal could be cancelled.
    rclpy.init(args=["placement_client", *ros_arguments], signal_handler_options=SignalHandlerOptions.NO)
    node = Node("placement_client")
    client = PlannerClient(node, arguments.timeout_s)
    for signal_number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signal_number, lambda *_: setattr(client, "interrupted", True))
    try:
        return (run_evaluate if arguments.command == "evaluate" else run_optimize)(client, arguments)
    except Interrupted:
        print("placement_client: interrupted (the goal, if any, was cancelled)", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (TimeoutError, RuntimeError) as error:
        print(f"placement_client: {error}", file=sys.stderr)
        return EXIT_FAILED
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    raise SystemExit(main())
