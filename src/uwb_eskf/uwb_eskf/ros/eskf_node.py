"""eskf_node: `imu` + `tdoa` → `odometry`, `pose` (and TF) at publish_rate_hz, `/diagnostics`.

A thin shell around the core: parameters become an EskfConfig and NodeSettings
(`uwb_eskf.node_settings`), messages become ImuSample/TdoaMeasurement for the same
MeasurementRunner that `replay` uses (forecasting over the IMU held for a late TDOA), and its
outputs become messages. The odometry is published from the IMU callback (every sample of a
420 Hz IMU, every 2–3 ms of a 1 kHz one; with `wait_for_stamp_order`, from whichever callback
released the sample) with the IMU sample's own stamp, thinned while the node is behind real
time (`HealthMonitor.publish_now`); the executor is rclpy's EventsExecutor, the cheapest per
message (../shared/docs/eskf_notes.md). Services: `reset` (std_srvs/Trigger) and `set_pose`
(uwb_tdoa_msgs/SetPose). Anchors come from `anchors_file` or, when it is empty, from the
latched `anchors` topic; a new constellation restarts the estimator.
"""

from __future__ import annotations

import gc
import math
import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger
from tf2_msgs.msg import TFMessage

from uwb_common.core.anchors import AnchorConstellation, load_anchors
from uwb_common.core.errors import ConfigurationError
from uwb_common.ros.anchor_msgs import from_anchor_array
from uwb_common.ros.diagnostics import to_diagnostic_array
from uwb_common.ros.node_main import spin_node
from uwb_common.ros.parameters import declare_parameters
from uwb_common.ros.paths import resolve_path
from uwb_common.ros.qos import LATCHED
from uwb_common.ros.stamps import to_stamp
from uwb_eskf.core.estimator import UwbImuEstimator
from uwb_eskf.core.health import HealthLimits, HealthMonitor
from uwb_eskf.core.measurements import ImuSample, TdoaMeasurement
from uwb_eskf.core.runner import MeasurementRunner, Step
from uwb_eskf.node_settings import PARAMETERS, settings_from
from uwb_eskf.ros.messages import OutputMessages, pose_covariance_of
from uwb_eskf.ros.wire_format import imu_fields, tdoa_fields
from uwb_tdoa_msgs.msg import AnchorArray, Tdoa, TdoaInnovation
from uwb_tdoa_msgs.srv import SetPose

TF_QOS = QoSProfile(depth=100)  # tf2_ros's DynamicBroadcasterQoS: reliable, volatile, keep last 100
# The inputs' queues hold the whole history, and at least MIN_INPUT_SPAN_S, at the input's rate
# (and half as much again), so that a node starved of CPU for seconds loses no input: it falls
# behind real time, thins its outputs (which lets it catch up) and says so, and its estimate stays
# `replay`'s. Shallower, the IMU queue overflowed first: five agents' filters on 2 cores with
# 1.5 s of IMU queued lost up to a third of their IMU and a tenth of their TDOA (the IMU ahead of
# them by more than the history), and each gap over imu_max_gap_s re-fixed a walking handheld.
INPUT_DEPTH_MARGIN = 1.5
MIN_INPUT_SPAN_S = 5.0
# The most TDOA an LPS sniffer delivers (s⁻¹): 16 anchors in TDoA3 at 25 Hz give ~400.
MAX_TDOA_RATE_HZ = 500.0
OUTPUT_DEPTH = 10
# The IMU unheard for this long (s; 40 samples of a 420 Hz one) has stopped or stalled.
IMU_SILENCE_S = 0.1
# A callback takes the messages waiting for at most this long (s), so that the timers (the
# diagnostics that say the node is behind) and the services are served also when it cannot keep up.
TAKE_WAITING_FOR_S = 0.05


def input_qos(rate_hz: float, history_length_s: float) -> QoSProfile:
    """Sensor-data QoS (best effort, keep last), deep enough for `history_length_s` (at least
    MIN_INPUT_SPAN_S) of an input at `rate_hz`."""
    depth = math.ceil(INPUT_DEPTH_MARGIN * rate_hz * max(history_length_s, MIN_INPUT_SPAN_S))
    return QoSProfile(depth=depth, reliability=qos_profile_sensor_data.reliability,
                      durability=qos_profile_sensor_data.durability, history=qos_profile_sensor_data.history)


class EskfNode(Node):
    def __init__(self, **node_options) -> None:
        super().__init__("eskf_node", **node_options)
        self._settings, self._config = settings_from(declare_parameters(self, PARAMETERS))
        settings = self._settings
        self._runner: MeasurementRunner | None = None
        self._anchors: AnchorConstellation | None = None
        self._health = HealthMonitor(HealthLimits(settings.expected_imu_rate_hz, settings.expected_tdoa_rate_hz,
                                                  settings.publish_rate_hz, settings.sensor_timeout_s,
                                                  settings.max_output_lag_s, settings.behind_output_rate_hz),
                                     time.monotonic(), self.get_fully_qualified_name())
        self._messages = OutputMessages(settings.map_frame, settings.base_link_frame)
        overridable = QoSOverridingOptions.with_default_policies()
        self._odometry_publisher = self.create_publisher(Odometry, "odometry", OUTPUT_DEPTH,
                                                         qos_overriding_options=overridable)
        # `pose` and `innovations` are built only while someone subscribes (matched events):
        # on a robot that reads only `odometry` they cost nothing.
        self._subscribed = {"pose": False, "innovations": False}
        self._pose_publisher = self.create_publisher(PoseWithCovarianceStamped, "pose", OUTPUT_DEPTH,
                                                     qos_overriding_options=overridable,
                                                     event_callbacks=self._watch("pose"))
        self._innovation_publisher = (self.create_publisher(TdoaInnovation, "innovations", 100,
                                                            event_callbacks=self._watch("innovations"))
                                      if settings.publish_innovations else None)
        self._diagnostics_publisher = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        # What tf2_ros's TransformBroadcaster publishes, without needing tf2_ros (not in the PyPI wheels).
        self._tf_publisher = self.create_publisher(TFMessage, "/tf", TF_QOS) if settings.publish_tf else None
        if settings.anchors_file:
            self._use_anchors(load_anchors(resolve_path(settings.anchors_file)))
        else:
            self.create_subscription(AnchorArray, "anchors", self._on_anchors, LATCHED)
        # Serialised inputs: the node reads only the fields it uses (wire_format), not rclpy's objects.
        history_s = self._config.history_length_s
        self._imu_subscription = self.create_subscription(Imu, "imu", self._on_imu,
                                                          input_qos(settings.expected_imu_rate_hz, history_s),
                                                          qos_overriding_options=overridable, raw=True)
        self._tdoa_subscription = self.create_subscription(Tdoa, "tdoa", self._on_tdoa,
                                                           input_qos(MAX_TDOA_RATE_HZ, history_s),
                                                           qos_overriding_options=overridable, raw=True)
        self.create_service(Trigger, "reset", self._on_reset)
        self.create_service(SetPose, "set_pose", self._on_set_pose)
        self.create_timer(settings.diagnostics_period_s, self._publish_diagnostics)
        self.create_timer(IMU_SILENCE_S, self._work_off_while_imu_silent)
        source = settings.anchors_file or "the `anchors` topic"
        self.get_logger().info(f"odometry at {settings.publish_rate_hz:g} Hz in '{settings.map_frame}'; "
                               f"anchors from {source}")

    def _watch(self, topic: str) -> PublisherEventCallbacks:
        def on_matched(status) -> None:
            self._subscribed[topic] = status.current_count > 0

        return PublisherEventCallbacks(matched=on_matched)

    # ------------------------------------------------------------------- anchors
    def _use_anchors(self, anchors: AnchorConstellation) -> None:
        if anchors.frame_id != self._settings.map_frame:
            self.get_logger().warning(f"the anchors are in frame '{anchors.frame_id}' but map_frame is "
                                      f"'{self._settings.map_frame}': the outputs are stamped with map_frame")
        self._anchors = anchors
        self._runner = MeasurementRunner(UwbImuEstimator(self._config, anchors), self._settings.publish_rate_hz,
                                         forecast=not self._settings.wait_for_stamp_order)
        self._health.estimator_replaced()
        self.get_logger().info(f"{len(anchors)} anchors from {anchors.source}: estimator started")

    def _on_anchors(self, message: AnchorArray) -> None:
        try:
            anchors = from_anchor_array(message, "the anchors topic")
        except ConfigurationError as error:
            self.get_logger().error(f"ignoring the constellation on `anchors`: {error}")
            return
        current = self._anchors
        if current is not None and current.ids == anchors.ids and (current.positions_m == anchors.positions_m).all():
            return
        self._use_anchors(anchors)

    # ------------------------------------------------------------------- data path
    def _on_imu(self, data: bytes) -> None:
        self._output_imu(data)
        self._output_waiting_imu()

    def _output_imu(self, data: bytes) -> None:
        """The sample to the runner and its output out (the work it defers waits)."""
        received_s = time.monotonic()
        self._health.imu_received(received_s)
        runner = self._runner
        if runner is None:
            return
        seconds, nanoseconds, accel, gyro = imu_fields(data)
        a, g = self._settings.accel_scale, self._settings.gyro_scale
        self._publish(runner.add(ImuSample(seconds + nanoseconds * 1e-9, (accel[0] * a, accel[1] * a, accel[2] * a),
                                           (gyro[0] * g, gyro[1] * g, gyro[2] * g), (seconds, nanoseconds))),
                      received_s)

    def _on_tdoa(self, data: bytes) -> None:
        self._add_tdoa(data)
        self._output_waiting_imu()

    def _add_tdoa(self, data: bytes) -> None:
        received_s = time.monotonic()
        self._health.tdoa_received(received_s)
        runner = self._runner
        if runner is None:
            return
        self._publish(runner.add(TdoaMeasurement(*tdoa_fields(data))), received_s)

    def _work_off_while_imu_silent(self) -> None:
        """The backlog of a late TDOA stream is worked off a share per IMU sample, so that no
        output waits behind it; an IMU that has gone silent (stopped, a recording ended) leaves
        no output to wait, and what it left is fused now rather than never. So is what still
        waits in the subscriptions: the executor can miss the wake-up for a stream's last
        messages (seen once: 15 TDOA that the node's reader had acknowledged, untaken 60 s after
        a recording's end), and no later message would bring them."""
        runner, last_imu_s, now_s = self._runner, self._health.last_imu_received_s, time.monotonic()
        if runner is None or last_imu_s is None or now_s - last_imu_s < IMU_SILENCE_S:
            return
        deadline_s = now_s + TAKE_WAITING_FOR_S
        while time.monotonic() < deadline_s and (self._take(self._imu_subscription, Imu, self._output_imu)
                                                  or self._take(self._tdoa_subscription, Tdoa, self._add_tdoa)):
            pass
        self._publish(runner.work_off_whole_backlog(), time.monotonic())

    def _output_waiting_imu(self) -> None:
        """The outputs of the IMU samples waiting in the subscription, then the work the runner
        deferred for them (`work_off_backlog`): the executor serves messages in arrival order,
        and a late TDOA stream's backlog (hundreds at once) or the deferred work would hold every
        sample queued behind it, hence the odometry. While the IMU may not run further ahead
        (`may_add_imu_ahead`), the TDOA waiting go in first: with a forecast, adding one costs
        little, its update is deferred. Their own callbacks then find nothing to take."""
        runner = self._runner
        if runner is None or not runner.forecasts:
            return  # the outputs wait for the TDOA anyway: the arrival order serves
        deadline_s = time.monotonic() + TAKE_WAITING_FOR_S
        while time.monotonic() < deadline_s:
            if runner.may_add_imu_ahead():
                if not self._take(self._imu_subscription, Imu, self._output_imu):
                    break
            elif not self._take(self._tdoa_subscription, Tdoa, self._add_tdoa):
                break
        self._publish(runner.work_off_backlog(), time.monotonic())

    @staticmethod
    def _take(subscription, message_type, handle) -> bool:
        """One message waiting in `subscription` to `handle` (False: none waits)."""
        with subscription.handle:
            taken = subscription.handle.take_message(message_type, True)
        if taken is None:
            return False
        handle(taken[0])
        return True

    def _publish(self, step: Step, received_s: float) -> None:
        """What a message led to: the outputs, each stamped with its IMU sample's own stamp, the
        innovations of the TDOA it released, the recoveries (logged, and in the diagnostics)."""
        health = self._health
        for output in step.outputs:
            if not health.publish_now(time.monotonic(), time.time() - output.time_s):
                continue
            seconds, nanoseconds = output.stamp
            odometry, pose = self._messages.serialise(output, seconds, nanoseconds)
            self._odometry_publisher.publish(odometry)
            if self._subscribed["pose"]:
                self._pose_publisher.publish(pose)
            if self._tf_publisher is not None:
                self._messages.fill_transform(output, Time(sec=seconds, nanosec=nanoseconds))
                self._tf_publisher.publish(self._messages.transforms)
            published_s = time.monotonic()
            health.output_published(published_s, published_s - received_s, time.time() - output.time_s,
                                    output.forecast_s)
        if step.innovations and self._subscribed["innovations"]:
            serialised, publish = self._messages.innovation, self._innovation_publisher.publish
            for innovation in step.innovations:
                publish(serialised(innovation))
        if step.recoveries:
            health.recoveries_recorded(step.recoveries)
            for event in step.recoveries:
                self.get_logger().warning(f"at {event.time_s:.3f} s {event.cause}: {event.action}")

    # -------------------------------------------------------------------- services
    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if self._runner is None:
            response.success, response.message = False, "no anchors yet: nothing to reset"
            return response
        self._runner.estimator.reset("reset service called")
        response.success, response.message = True, "estimator reset: levelling, then a new multilateration fix"
        return response

    def _on_set_pose(self, request: SetPose.Request, response: SetPose.Response) -> SetPose.Response:
        pose = request.pose
        frame = pose.header.frame_id
        if self._runner is None:
            response.success, response.message = False, "no anchors yet: the estimator has not started"
        elif frame and frame != self._settings.map_frame:
            response.success = False
            response.message = f"the pose must be in map_frame '{self._settings.map_frame}', got '{frame}'"
        else:
            position, orientation = pose.pose.pose.position, pose.pose.pose.orientation
            try:
                self._runner.estimator.set_pose((position.x, position.y, position.z),
                                                (orientation.w, orientation.x, orientation.y, orientation.z),
                                                pose_covariance_of(pose))
            except ValueError as error:
                response.success, response.message = False, str(error)
            else:
                response.success = True
                response.message = f"tracking from ({position.x:.3f}, {position.y:.3f}, {position.z:.3f}) m"
        return response

    # ----------------------------------------------------------------- diagnostics
    def _publish_diagnostics(self) -> None:
        now_s = time.monotonic()
        runner = self._runner
        if runner is None:
            reports = self._health.reports(now_s, None,
                                           waiting_for="no anchors yet: waiting for the latched `anchors` topic")
        else:
            reports = self._health.reports(now_s, runner.estimator, runner.counters())
        self._diagnostics_publisher.publish(
            to_diagnostic_array(reports, self.get_fully_qualified_name(), to_stamp(time.time())))


def _steady_garbage_collection(node: EskfNode) -> None:
    """What exists once the node is built lives as long as it does: gc.freeze() keeps the
    collector from scanning it again at every collection of the hot path's short-lived
    tuples, which otherwise shows as millisecond stalls in the output."""
    gc.collect()
    gc.freeze()


def main(args: list[str] | None = None) -> int:
    return spin_node(EskfNode, args, start=_steady_garbage_collection, make_executor=EventsExecutor)


if __name__ == "__main__":
    raise SystemExit(main())
