"""placement_node: the EvaluatePlacement service and the OptimizePlacement action over the core.

A bad request (unknown environment, empty sample set, fewer than 4 anchors, bad pairs, too
large a heatmap) is answered with success = false and the reason, never a crash. Each
successful result is published, latched, for RViz: `placement_markers` (anchors, pair
lines, heatmap cells as a coloured cube list), `placement_anchors` (AnchorArray) and
`placement_heatmap` (PlacementHeatmap, when one was computed).

An optimization runs in a thread of its own, so evaluate_placement keeps answering; goals
run one at a time in arrival order. Before one starts its memory and least run time are
estimated (`core/workload.py`) and a goal beyond `max_memory_mb` or `max_duration_s` is
aborted with the reason. A running goal publishes its progress as feedback, and stops within
a fraction of a second when cancelled or when the node shuts down.
"""

from __future__ import annotations

import math
import time
import traceback
from dataclasses import replace

import numpy as np
from geometry_msgs.msg import Point
from matplotlib import colormaps
from rclpy.action import ActionServer, CancelResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from uwb_common.core.anchors import AnchorConstellation
from uwb_common.core.errors import ConfigurationError
from uwb_common.core.parameter_spec import ParameterSpec, not_empty, one_of
from uwb_common.ros.anchor_msgs import from_anchor_array, to_anchor_array, to_anchor_markers
from uwb_common.ros.node_main import spin_node
from uwb_common.ros.parameters import declare_parameters
from uwb_common.ros.paths import resolve_path
from uwb_common.ros.qos import LATCHED
from uwb_placement.core.bound import evaluate_bound, summarise
from uwb_placement.core.environment import Environment, load_environment
from uwb_placement.core.heatmap import Heatmap, compute_heatmap, heatmap_grid
from uwb_placement.core.optimizer import OptimizerProgress, OptimizerSettings, as_selection, optimize_placement
from uwb_placement.core.pairs import PAIR_SET_KINDS, pair_indices, pairs_for
from uwb_placement.core.samples import MAX_GRID_CELLS, SampleSelection
from uwb_placement.core.workload import admit
from uwb_tdoa_msgs.action import OptimizePlacement
from uwb_tdoa_msgs.msg import AnchorArray, PlacementHeatmap
from uwb_tdoa_msgs.srv import EvaluatePlacement

EXPLICIT_SAMPLES = "explicit"
MINIMUM_ANCHORS = 4


class RequestError(ValueError):
    """A service request cannot be served; the message is the response's reason."""


class GoalStoppedError(Exception):
    """The running goal was cancelled, or the node is shutting down."""


# Feedback after a search at most this often (s); anchor counts always.
_FEEDBACK_PERIOD_S = 0.25


PARAMETERS = (
    ParameterSpec("environments_directory", "package://uwb_placement/config/environments",
                  "Directory of environment YAML files that requests name (path or package://pkg/path).",
                  validator=not_empty("must name a directory of environment YAML files"), read_only=True),
    ParameterSpec("sigma_m", 0.1, "LOS TDOA noise std (m) for requests that leave sigma at 0.",
                  float_range=(1e-3, 2.0)),
    ParameterSpec("pair_kind", "disjoint", "Optimizer pair set for requests that leave pairs empty.",
                  validator=one_of(PAIR_SET_KINDS)),
    ParameterSpec("heatmap_resolution_m", 0.1, "Heatmap cell size (m) for requests that leave it at 0.",
                  float_range=(0.01, 5.0)),
    ParameterSpec("max_heatmap_cells", 250_000, "Largest heatmap a request may ask for (cells).",
                  integer_range=(1, MAX_GRID_CELLS)),
    ParameterSpec("restarts", OptimizerSettings.restarts, "Random starts searched per anchor count in the optimizer.",
                  integer_range=(0, 100)),
    ParameterSpec("budget_s", OptimizerSettings.budget_s, "Wall-clock time an optimization may take, for goals that "
                  "leave budget_s at 0 (s).", float_range=(0.1, 86400.0)),
    ParameterSpec("workers", 0, "Processes an optimization searches on; 0: one per core.", integer_range=(0, 256)),
    ParameterSpec("max_memory_mb", 0, "Largest estimated memory an optimization may take (MB); 0: 80% of the "
                  "memory available when it starts.", integer_range=(0, 1 << 20)),
    ParameterSpec("max_duration_s", 600.0, "Goals whose least estimated run time here exceeds this are aborted "
                  "before they start (s).", float_range=(1.0, 86400.0)),
    ParameterSpec("marker_scale_m", 0.25, "Anchor sphere diameter in RViz (m).", float_range=(0.01, 2.0)),
)


class PlacementNode(Node):
    def __init__(self) -> None:
        super().__init__("placement_node")
        declare_parameters(self, PARAMETERS)
        self._environments_directory = resolve_path(self._parameter("environments_directory"))
        if not self._environments_directory.is_dir():
            raise ConfigurationError(f"environments_directory {self._environments_directory} is not a directory")
        self._markers_publisher = self.create_publisher(MarkerArray, "placement_markers", LATCHED)
        self._anchors_publisher = self.create_publisher(AnchorArray, "placement_anchors", LATCHED)
        self._heatmap_publisher = self.create_publisher(PlacementHeatmap, "placement_heatmap", LATCHED)
        # Separate groups on a multi-threaded executor: evaluations answer during an optimization.
        self.create_service(EvaluatePlacement, "evaluate_placement", self._on_evaluate,
                            callback_group=MutuallyExclusiveCallbackGroup())
        self._optimize_server = ActionServer(
            self, OptimizePlacement, "optimize_placement", self._execute_optimize,
            callback_group=MutuallyExclusiveCallbackGroup(), cancel_callback=lambda _goal: CancelResponse.ACCEPT)
        self.get_logger().info(f"serving evaluate_placement and optimize_placement; environments in "
                               f"{self._environments_directory}")

    def _parameter(self, name: str):
        return self.get_parameter(name).value

    def _on_evaluate(self, request: EvaluatePlacement.Request, response: EvaluatePlacement.Response):
        try:
            environment = self._environment(request.environment)
            constellation = from_anchor_array(AnchorArray(header=Header(frame_id=environment.frame_id),
                                                          anchors=request.anchors), "request.anchors")
            if len(constellation) < MINIMUM_ANCHORS:
                raise RequestError(f"{len(constellation)} anchors given; at least {MINIMUM_ANCHORS} are needed")
            not_finite = [i for i, p in zip(constellation.ids, constellation.positions_m, strict=True)
                          if not np.isfinite(p).all()]
            if not_finite:
                raise RequestError(f"anchor {not_finite[0]} has a non-finite position")
            pairs = pair_indices(pairs_for(request.pairs.strip(), constellation.ids), constellation.ids)
            points = self._samples(environment, request.sample_set, request.points).points_m
            # Only a sigma ≤ 0 means "the node's": NaN is refused by the bound's check, not replaced.
            sigma_m = self._parameter("sigma_m") if request.sigma <= 0 else request.sigma
            result = evaluate_bound(environment, points, constellation.positions_m, pairs, sigma_m)
            heatmap = self._heatmap(request, environment, constellation.positions_m, pairs, sigma_m)
        except ValueError as error:  # RequestError, ConfigurationError, PairSpecError and numeric refusals
            return self._refuse(response, "evaluate_placement", error)
        except Exception as error:
            return self._refuse_unexpected(response, "evaluate_placement", error)
        summary = summarise(result)
        response.success = True
        response.points = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in points]
        response.rmse = [float(v) for v in result.rmse_m]
        response.mean_rmse = float(summary["mean_rmse_m"]) if summary["mean_rmse_m"] is not None else float("inf")
        response.max_rmse = float(summary["max_rmse_m"]) if summary["max_rmse_m"] is not None else float("inf")
        response.unobservable_points = summary["unobservable_points"]
        response.message = (f"{environment.name}: mean bound {response.mean_rmse:.3f} m over {len(points)} points, "
                            f"{response.unobservable_points} unobservable")
        self._publish(environment, constellation, pairs, heatmap, response)
        return response

    def _execute_optimize(self, goal_handle) -> OptimizePlacement.Result:
        request, result = goal_handle.request, OptimizePlacement.Result()
        try:
            environment = self._environment(request.environment)
            selection = self._samples(environment, request.sample_set, request.points)
            # A goal's own budget beyond max_duration_s is refused (workload.py); the node's is capped.
            budget_s = request.budget_s if request.budget_s > 0 else min(self._parameter("budget_s"),
                                                                         self._parameter("max_duration_s"))
            settings = OptimizerSettings(
                sigma_m=self._parameter("sigma_m"), pair_kind=request.pairs.strip() or self._parameter("pair_kind"),
                target_rmse_m=request.target_rmse, max_anchors=request.max_anchors,
                min_anchors=request.min_anchors or None, restarts=self._parameter("restarts"), seed=request.seed,
                budget_s=budget_s, workers=self._parameter("workers"),
            )
            settings, feedback = self._admit(goal_handle, environment, selection, settings)
            outcome = optimize_placement(environment, selection, settings, progress=feedback,
                                         checkpoint=lambda: self._check_running(goal_handle))
            pairs = np.array(outcome.pairs)
            heatmap = self._heatmap(request, environment, outcome.positions_m, pairs, settings.sigma_m)
        except GoalStoppedError:
            return self._stop(goal_handle, result)
        except ValueError as error:  # RequestError, ConfigurationError and numeric refusals
            goal_handle.abort()
            return self._refuse(result, "optimize_placement", error)
        except Exception as error:
            goal_handle.abort()
            return self._refuse_unexpected(result, "optimize_placement", error)
        constellation = AnchorConstellation(environment.frame_id, tuple(range(len(outcome.positions_m))),
                                            outcome.positions_m, f"optimize_placement({environment.name})")
        result.success, result.target_met = True, outcome.target_met
        result.anchors = to_anchor_array(constellation, self.get_clock().now().to_msg())
        result.pair_first = [int(i) for i, _ in outcome.pairs]
        result.pair_second = [int(j) for _, j in outcome.pairs]
        result.mean_rmse, result.baseline_rmse = outcome.objective_m, outcome.baseline_objective_m
        result.floor_rmse, result.budget_exhausted = outcome.floor_m, outcome.budget_exhausted
        result.sample_sets = list(outcome.selection.names)
        result.sample_set_weights = list(outcome.selection.weights)
        result.sample_set_mean_rmse = list(outcome.set_means_m)
        result.pairs_tried = [step.pairs for step in outcome.history]
        result.mean_rmse_tried = [step.objective_m for step in outcome.history]
        result.searches_tried = [step.spread.searches for step in outcome.history]
        result.near_best_tried = [step.spread.near_best for step in outcome.history]
        result.worst_mean_rmse_tried = [step.spread.worst_m for step in outcome.history]
        result.rmse = [float(v) for v in outcome.bound.rmse_m]
        verdict = "meets" if outcome.target_met else "cannot meet (infeasible within max_anchors)"
        budget = "; the budget ended the search" if outcome.budget_exhausted else ""
        result.message = (f"{environment.name}: {len(constellation)} anchors / {len(outcome.pairs)} pairs, mean bound "
                          f"{outcome.objective_m:.3f} m {verdict} the {request.target_rmse} m target over "
                          f"{outcome.selection.describe()}; {outcome.history[-1].spread.describe()}{budget}")
        self._publish(environment, constellation, pairs, heatmap, result)
        goal_handle.succeed()
        return result

    def _admit(self, goal_handle, environment: Environment, selection: SampleSelection,
               settings: OptimizerSettings) -> tuple[OptimizerSettings, _GoalFeedback]:
        """The settings on the workers the memory holds and the goal's feedback publisher, once
        its estimated memory and time are within the limits; WorkloadError (a ValueError) with
        the estimate otherwise."""
        max_memory_mb = self._parameter("max_memory_mb")
        workload, _ = admit(environment, selection.points_m, settings, max_memory_mb * 1e6 or None,
                            self._parameter("max_duration_s"))
        return replace(settings, workers=workload.workers), _GoalFeedback(goal_handle, settings.budget_s)

    def _check_running(self, goal_handle) -> None:
        if goal_handle.is_cancel_requested or not self.context.ok():
            raise GoalStoppedError

    def _stop(self, goal_handle, result):
        result.success = False
        if not self.context.ok():  # shutting down: nobody is left to tell
            result.message = "the node shut down"
            return result
        result.message = "cancelled"
        self.get_logger().info("optimize_placement goal cancelled")
        goal_handle.canceled()
        return result

    def _refuse_unexpected(self, response, service: str, error: Exception):
        """A failure no check foresaw: answered with its name, logged with its traceback for the
        maintainers; the node goes on serving."""
        self.get_logger().error(f"{service} failed unexpectedly:\n{traceback.format_exc()}")
        return self._refuse(response, service, f"internal error ({type(error).__name__}: {error}); please report it")

    def _refuse(self, response, service: str, error: Exception | str):
        response.success = False
        response.message = str(error)
        self.get_logger().warning(f"{service} refused: {error}")
        return response

    def _environment(self, name: str) -> Environment:
        name = name.strip()
        if not name:
            raise RequestError("no environment named in the request")
        if name.startswith("package://") or "/" in name:
            path = resolve_path(name)
        else:
            path = self._environments_directory / (name if name.endswith(".yaml") else f"{name}.yaml")
        if not path.is_file():
            known = ", ".join(sorted(p.stem for p in self._environments_directory.glob("*.yaml")))
            raise RequestError(f"unknown environment '{name}': no file {path} (known: {known})")
        return load_environment(path)

    @staticmethod
    def _samples(environment: Environment, sample_set: str, points: list[Point]) -> SampleSelection:
        if sample_set.strip() != EXPLICIT_SAMPLES:
            return environment.selection(sample_set.strip() or None)
        if not points:
            raise RequestError(f"empty sample set: sample_set is '{EXPLICIT_SAMPLES}' but no points were given")
        points_m = np.array([(p.x, p.y, p.z) for p in points], float)
        not_finite = np.flatnonzero(~np.isfinite(points_m).all(axis=1))
        if not_finite.size:
            first = int(not_finite[0])
            raise RequestError(f"points[{first}] has a non-finite coordinate {points_m[first].tolist()}")
        return as_selection(points_m)

    def _heatmap(self, request, environment: Environment, anchors_m, pairs, sigma_m: float) -> Heatmap | None:
        if not request.heatmap:
            return None
        if not (math.isfinite(request.heatmap_height) and math.isfinite(request.heatmap_resolution)):
            raise RequestError(f"heatmap_height ({request.heatmap_height}) and heatmap_resolution "
                               f"({request.heatmap_resolution}) must be finite")
        resolution_m = request.heatmap_resolution if request.heatmap_resolution > 0 else \
            self._parameter("heatmap_resolution_m")
        rows, columns = heatmap_grid(environment, request.heatmap_height, resolution_m).shape()
        if rows * columns > self._parameter("max_heatmap_cells"):
            raise RequestError(f"a heatmap at {resolution_m} m has {rows * columns} cells, more than "
                               f"max_heatmap_cells ({self._parameter('max_heatmap_cells')})")
        return compute_heatmap(environment, anchors_m, pairs, sigma_m, request.heatmap_height, resolution_m)

    def _publish(self, environment: Environment, constellation: AnchorConstellation, pairs: np.ndarray,
                 heatmap: Heatmap | None, response) -> None:
        stamp = self.get_clock().now().to_msg()
        header = Header(stamp=stamp, frame_id=environment.frame_id)
        markers = to_anchor_markers(constellation, stamp, self._parameter("marker_scale_m"))
        markers.markers.append(_pair_lines(header, constellation.positions_m, pairs))
        if heatmap is not None:
            message = _heatmap_message(header, heatmap)
            response.heatmap_grid = message
            markers.markers.append(_heatmap_cells(header, heatmap))
            self._heatmap_publisher.publish(message)
        self._markers_publisher.publish(markers)
        self._anchors_publisher.publish(to_anchor_array(constellation, stamp))


class _GoalFeedback:
    """Publishes an optimization's progress as the goal's feedback (searches rate-limited)."""

    def __init__(self, goal_handle, budget_s: float) -> None:
        self._goal_handle, self._budget_s = goal_handle, budget_s
        self._last_s = -math.inf

    def __call__(self, progress: OptimizerProgress) -> None:
        now_s = time.monotonic()
        if progress.event == "search" and now_s - self._last_s < _FEEDBACK_PERIOD_S:
            return
        self._last_s = now_s
        self._goal_handle.publish_feedback(OptimizePlacement.Feedback(
            stage=progress.describe(), anchors=progress.anchors, pairs=progress.pairs, start=progress.searches_done,
            starts=progress.searches, workers=progress.workers, best_mean_rmse=progress.best_objective_m,
            work_done=min(progress.elapsed_s / self._budget_s, 1.0),
            estimated_remaining_s=max(self._budget_s - progress.elapsed_s, 0.0)))


def _heatmap_message(header: Header, heatmap: Heatmap) -> PlacementHeatmap:
    return PlacementHeatmap(
        header=header, origin_x=heatmap.origin_xy_m[0], origin_y=heatmap.origin_xy_m[1], height=heatmap.height_m,
        resolution=heatmap.resolution_m, columns=heatmap.columns, rows=heatmap.rows,
        values=heatmap.rmse_m.astype(np.float32).ravel().tolist(),
    )


def _pair_lines(header: Header, anchors_m: np.ndarray, pairs: np.ndarray) -> Marker:
    marker = Marker(header=header, ns="anchor_pairs", id=0, type=Marker.LINE_LIST, action=Marker.ADD)
    marker.pose.orientation.w = 1.0
    marker.scale.x = 0.03
    marker.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=0.8)
    marker.points = [Point(x=float(x), y=float(y), z=float(z)) for pair in pairs for x, y, z in anchors_m[pair]]
    return marker


def _heatmap_cells(header: Header, heatmap: Heatmap) -> Marker:
    """Observable cells as one CUBE_LIST coloured by the bound (viridis, 0 to the 98th percentile)."""
    marker = Marker(header=header, ns="rmse_heatmap", id=0, type=Marker.CUBE_LIST, action=Marker.ADD)
    marker.pose.orientation.w = 1.0
    marker.scale.x = marker.scale.y = heatmap.resolution_m
    marker.scale.z = 0.01
    rows, columns = np.nonzero(np.isfinite(heatmap.rmse_m))
    values = heatmap.rmse_m[rows, columns]
    top = float(np.percentile(values, 98)) if values.size else 1.0
    colours = colormaps["viridis"](np.clip(values / max(top, 1e-9), 0.0, 1.0))
    x0, y0 = heatmap.origin_xy_m
    marker.points = [Point(x=x0 + (c + 0.5) * heatmap.resolution_m, y=y0 + (r + 0.5) * heatmap.resolution_m,
                           z=heatmap.height_m) for r, c in zip(rows.tolist(), columns.tolist(), strict=True)]
    marker.colors = [ColorRGBA(r=float(r), g=float(g), b=float(b), a=0.8) for r, g, b, _ in colours]
    return marker


def main(args: list[str] | None = None) -> int:
    # Three threads: the running goal, evaluate_placement, and the action's goal/cancel/result services.
    return spin_node(PlacementNode, args, make_executor=lambda: MultiThreadedExecutor(num_threads=3))


if __name__ == "__main__":
    raise SystemExit(main())
