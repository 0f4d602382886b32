"""lps_driver_node: a Loco Positioning node in sniffer mode and an LSM9DS1 -> `tdoa`, `imu`, `/diagnostics`.

A managed (lifecycle) node: configure opens the serial port (and the I2C bus), active
publishes. Constructing it opens nothing; with `autostart` (default) `main` configures and
activates it, since nothing else manages it on machines without launch. The port is read in its own thread, the IMU
is polled in another; the executor only runs the diagnostics timer and services.
"""

from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.lifecycle import Node as LifecycleNode
from rclpy.lifecycle import State, TransitionCallbackReturn
from rclpy.qos import qos_profile_sensor_data
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import Imu
from smbus2 import SMBus
from std_msgs.msg import Header

from lps_driver.core.diagnostics import anchor_reports, imu_report, link_report, sniffer_report
from lps_driver.core.imu_stream import ImuStream
from lps_driver.core.lsm9ds1 import ACCEL_SCALES_G, GYRO_SCALES_DPS, ODR_CODES_HZ, ImuConfig, ImuSample, Lsm9ds1
from lps_driver.core.serial_link import SerialLink
from lps_driver.core.sniffer_pipeline import SnifferPipeline
from lps_driver.core.tdoa_engine import TdoaEngine
from uwb_common.core.anchors import AnchorConstellation, load_anchors
from uwb_common.core.errors import ConfigurationError
from uwb_common.core.parameter_spec import ParameterSpec, not_empty, one_of
from uwb_common.ros.anchor_msgs import to_anchor_array
from uwb_common.ros.diagnostics import to_diagnostic_array
from uwb_common.ros.node_main import spin_node
from uwb_common.ros.parameters import declare_parameters
from uwb_common.ros.paths import resolve_path
from uwb_common.ros.qos import LATCHED
from uwb_common.ros.stamps import to_stamp
from uwb_tdoa_msgs.msg import AnchorArray, Tdoa

IMU_SOURCES = ("lsm9ds1", "none")


PARAMETERS = (
    ParameterSpec("port", "/dev/ttyACM0", "Serial port of the LPS node (USB CDC ACM).", validator=not_empty(),
                  read_only=True),
    ParameterSpec("autostart", True, "Configure and activate at start-up (false: wait for a lifecycle manager).",
                  read_only=True),
    ParameterSpec("tdoa_frame_id", "uwb_tag", "header.frame_id of the Tdoa messages.", validator=not_empty(),
                  read_only=True),
    ParameterSpec("tdoa_variance_m2", 0.0, "Variance published with each TDOA (m²); 0 lets the consumer decide.",
                  float_range=(0.0, 100.0), read_only=True),
    ParameterSpec("max_clock_offset_ppm", 50.0, "Largest plausible tag/anchor clock offset (ppm).",
                  float_range=(1.0, 500.0), read_only=True),
    ParameterSpec("baseline_margin_m", 0.2, "Accept |Δd| up to the anchor baseline plus this (m).",
                  float_range=(0.0, 10.0), read_only=True),
    ParameterSpec("anchors_file", "", "Surveyed anchor constellation (a path or package://pkg/path); when given, "
                  "the baseline is the surveyed distance and a time of flight that disagrees with it is rejected "
                  "as a corrupted frame (the serial framing has no checksum).", read_only=True),
    ParameterSpec("surveyed_tof_tolerance_m", 0.5, "Largest disagreement of a time of flight with the surveyed "
                  "anchor distance (m).", float_range=(0.01, 10.0), read_only=True),
    ParameterSpec("silent_anchor_timeout_s", 1.0, "An anchor unheard this long is reported silent (s).",
                  float_range=(0.05, 3600.0), read_only=True),
    ParameterSpec("diagnostics_period_s", 1.0, "Period of /diagnostics (s).", float_range=(0.05, 60.0),
                  read_only=True),
    ParameterSpec("reconnect_backoff_max_s", 2.0, "Longest wait between attempts to reopen the port (s).",
                  float_range=(0.05, 60.0), read_only=True),
    ParameterSpec("publish_anchor_positions", False, "Publish LPP anchor positions heard on air on `anchors`.",
                  read_only=True),
    ParameterSpec("anchors_frame_id", "map", "Frame of the anchor positions the anchors announce.",
                  validator=not_empty(), read_only=True),
    ParameterSpec("imu_source", "lsm9ds1", "lsm9ds1, or none when another node publishes the IMU.",
                  validator=one_of(IMU_SOURCES), read_only=True),
    ParameterSpec("imu_frame_id", "imu_link", "header.frame_id of the Imu messages.", validator=not_empty(),
                  read_only=True),
    ParameterSpec("i2c_bus", 1, "I2C bus number (/dev/i2c-N).", integer_range=(0, 255), read_only=True),
    ParameterSpec("i2c_address", 0x6B, "LSM9DS1 accelerometer/gyroscope address (0x6B or 0x6A).",
                  validator=one_of((0x6A, 0x6B), show=lambda address: f"0x{address:02x}"), read_only=True),
    ParameterSpec("imu_rate_hz", 476.0, "LSM9DS1 output data rate (Hz).", validator=one_of(sorted(ODR_CODES_HZ)),
                  read_only=True),
    ParameterSpec("imu_accel_range_g", 4, "Accelerometer full scale (±g).", validator=one_of(sorted(ACCEL_SCALES_G)),
                  read_only=True),
    ParameterSpec("imu_gyro_range_dps", 500, "Gyroscope full scale (±°/s).", validator=one_of(sorted(GYRO_SCALES_DPS)),
                  read_only=True),
    ParameterSpec("imu_accel_noise_stddev_m_s2", 0.02, "Accelerometer white noise per sample (m/s²).",
                  float_range=(0.0, 10.0), read_only=True),
    ParameterSpec("imu_gyro_noise_stddev_rad_s", 0.002, "Gyroscope white noise per sample (rad/s).",
                  float_range=(0.0, 10.0), read_only=True),
)


class LpsDriverNode(LifecycleNode):
    def __init__(self, open_i2c_bus=None, **node_options) -> None:
        """`open_i2c_bus(bus_number)` returns an smbus2-like bus: smbus2.SMBus unless a test gives another."""
        super().__init__("lps_driver_node", **node_options)
        self._settings = declare_parameters(self, PARAMETERS)
        self._open_i2c_bus = open_i2c_bus or SMBus
        # Read once here, not per message on the serial thread.
        self._tdoa_frame_id: str = self._settings["tdoa_frame_id"]
        self._tdoa_variance_m2: float = self._settings["tdoa_variance_m2"]
        self._streaming = False
        self._link: SerialLink | None = None
        self._imu_stream: ImuStream | None = None
        self._pipeline: SnifferPipeline | None = None
        # What on_configure creates: None until then, so that a stop signal in the middle of it
        # (launch stopping a node that is still starting) releases only what exists.
        self._tdoa_publisher = self._imu_publisher = self._anchors_publisher = None
        self._diagnostics_publisher = self._diagnostics_timer = None
        self._published_anchors: dict[int, tuple[float, float, float]] = {}
        self._imu_samples_at_last_report = 0  # of the current stream: a new one counts from 0
        self._last_report_s = time.time()
        self._configure_error = ""
        self._answer_unavailable_transitions()

    def _answer_unavailable_transitions(self) -> None:
        """rclpy 7.1's change_state lets the RCLError of a transition the current state does
        not have (configure when inactive, an unknown id) escape the service and end the node:
        answer those success = false, as it does an unknown label."""
        change_state = self._service_change_state.callback

        def guarded(request, response):
            transition = request.transition
            available = self._state_machine.available_transitions
            # As rclpy resolves it: by the label when one is given, else by the id.
            if not any((label == transition.label) if transition.label else (transition_id == transition.id)
                       for transition_id, label, *_ in available):
                self.get_logger().warning(
                    f"change_state refused: no transition {transition.label or transition.id} from state "
                    f"'{self._state_machine.current_state[1]}' (available: {', '.join(t[1] for t in available)})")
                response.success = False
                return response
            return change_state(request, response)

        self._service_change_state.callback = guarded

    def autostart(self) -> None:
        """Configure and activate when `autostart` is set (nothing else manages the node where
        there is no launch); ConfigurationError with the reason when configuring fails."""
        if self._settings["autostart"]:
            if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                raise ConfigurationError(self._configure_error)
            self.trigger_activate()

    # Lifecycle -------------------------------------------------------------------------

    def on_configure(self, state: State) -> TransitionCallbackReturn:
        p = self._settings
        try:
            surveyed = load_anchors(resolve_path(p["anchors_file"])) if p["anchors_file"] else None
        except ConfigurationError as error:
            self._configure_error = f"anchors_file: {error}"
            self.get_logger().error(self._configure_error)
            return TransitionCallbackReturn.FAILURE
        try:
            imu = self._configure_imu() if p["imu_source"] == "lsm9ds1" else None
        except (ConfigurationError, OSError) as error:
            self._configure_error = f"IMU (imu_source lsm9ds1, I2C bus {p['i2c_bus']}): {error}"
            self.get_logger().error(self._configure_error)
            return TransitionCallbackReturn.FAILURE
        # Sensor-data QoS by default; qos_overrides./tdoa.publisher.* in the params file changes it.
        overridable = QoSOverridingOptions.with_default_policies()
        self._tdoa_publisher = self.create_lifecycle_publisher(Tdoa, "tdoa", qos_profile_sensor_data,
                                                               qos_overriding_options=overridable)
        self._imu_publisher = self.create_lifecycle_publisher(Imu, "imu", qos_profile_sensor_data,
                                                              qos_overriding_options=overridable)
        self._anchors_publisher = (self.create_lifecycle_publisher(AnchorArray, "anchors", LATCHED)
                                   if p["publish_anchor_positions"] else None)
        self._diagnostics_publisher = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._pipeline = SnifferPipeline(TdoaEngine(
            max_clock_offset_ppm=p["max_clock_offset_ppm"], baseline_margin_m=p["baseline_margin_m"],
            surveyed_m=None if surveyed is None else {i: tuple(surveyed.position_m(i)) for i in surveyed.ids},
            tof_tolerance_m=p["surveyed_tof_tolerance_m"]))
        self._link = SerialLink(p["port"], self._on_serial_data, on_connect=self._on_serial_connect,
                                backoff_max_s=p["reconnect_backoff_max_s"])
        self._link.start()
        if imu is not None:
            self._imu_message = self._imu_template(imu.config)
            self._imu_stream = ImuStream(imu, self._on_imu_sample)
            self._imu_samples_at_last_report, self._last_report_s = 0, time.time()
            self._imu_stream.start()
        self._diagnostics_timer = self.create_timer(p["diagnostics_period_s"], self._publish_diagnostics)
        self.get_logger().info(f"reading {p['port']}; IMU: {p['imu_source']}")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: State) -> TransitionCallbackReturn:
        self._streaming = True
        return super().on_activate(state)

    def on_deactivate(self, state: State) -> TransitionCallbackReturn:
        self._streaming = False
        return super().on_deactivate(state)

    def on_cleanup(self, state: State) -> TransitionCallbackReturn:
        self._release()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: State) -> TransitionCallbackReturn:
        self._release()
        return TransitionCallbackReturn.SUCCESS

    def destroy_node(self) -> None:
        self._release()
        super().destroy_node()

    def _release(self) -> None:
        self._streaming = False
        if self._link is not None:
            self._link.stop()
            self._link = None
        if self._imu_stream is not None:
            self._imu_stream.stop()
            self._imu_stream = None
        if self._diagnostics_timer is not None:
            self.destroy_timer(self._diagnostics_timer)
            self._diagnostics_timer = None
        for name in ("_tdoa_publisher", "_imu_publisher", "_anchors_publisher", "_diagnostics_publisher"):
            if getattr(self, name) is not None:
                self.destroy_publisher(getattr(self, name))
                setattr(self, name, None)
        self._pipeline = None

    # Data paths (serial and IMU threads) ----------------------------------------------

    def _on_serial_connect(self) -> None:
        self._pipeline.restart()
        self.get_logger().info(f"opened {self._settings['port']}")

    def _on_serial_data(self, chunk: bytes, host_time_s: float) -> None:
        measurements = self._pipeline.feed(chunk, host_time_s)
        if not self._streaming:
            return
        frame_id, variance_m2 = self._tdoa_frame_id, self._tdoa_variance_m2
        for measurement in measurements:
            self._publish_from_thread(self._tdoa_publisher, Tdoa(
                header=Header(stamp=to_stamp(measurement.host_time_s), frame_id=frame_id),
                anchor_a=measurement.reference_id, anchor_b=measurement.sender_id,
                distance_diff=measurement.distance_diff_m, variance=variance_m2))

    def _configure_imu(self) -> Lsm9ds1:
        p = self._settings
        config = ImuConfig(address=p["i2c_address"], rate_hz=p["imu_rate_hz"], accel_range_g=p["imu_accel_range_g"],
                           gyro_range_dps=p["imu_gyro_range_dps"])
        imu = Lsm9ds1(self._open_i2c_bus(p["i2c_bus"]), config)
        try:
            imu.configure()
        except (ConfigurationError, OSError):
            imu.close()  # a failed configure must not keep /dev/i2c-N open
            raise
        return imu

    def _imu_template(self, config: ImuConfig) -> Imu:
        p = self._settings
        message = Imu()
        message.header.frame_id = p["imu_frame_id"]
        message.orientation_covariance[0] = -1.0  # no orientation estimate
        accel = config.accel_variance_m2_s4(p["imu_accel_noise_stddev_m_s2"])
        gyro = config.gyro_variance_rad2_s2(p["imu_gyro_noise_stddev_rad_s"])
        for k in (0, 4, 8):
            message.linear_acceleration_covariance[k] = accel
            message.angular_velocity_covariance[k] = gyro
        return message

    def _on_imu_sample(self, sample: ImuSample, host_time_s: float) -> None:
        if not self._streaming:
            return
        message = self._imu_message
        message.header.stamp = to_stamp(host_time_s)
        acceleration, rate = message.linear_acceleration, message.angular_velocity
        acceleration.x, acceleration.y, acceleration.z = sample.linear_acceleration_m_s2
        rate.x, rate.y, rate.z = sample.angular_velocity_rad_s
        self._publish_from_thread(self._imu_publisher, message)

    def _publish_from_thread(self, publisher, message) -> None:
        if not self._streaming:
            return
        try:
            publisher.publish(message)
        except _rclpy.RCLError:
            if self.context.ok():
                raise
            self._streaming = False  # Ctrl-C: the context went away before the node stopped this thread

    # Diagnostics (executor) ------------------------------------------------------------

    def _publish_diagnostics(self) -> None:
        now_s = time.time()
        link, pipeline = self._link, self._pipeline
        if link is None or pipeline is None:
            return
        health = pipeline.health(now_s)
        node = self.get_fully_qualified_name()
        reports = [link_report(node, link.port, link.stats), sniffer_report(node, health, link.stats.connected),
                   *anchor_reports(node, health, self._settings["silent_anchor_timeout_s"]),
                   imu_report(node, *self._imu_rate(now_s))]
        self._diagnostics_publisher.publish(to_diagnostic_array(reports, link.port, to_stamp(now_s)))
        self._publish_anchor_positions(pipeline)

    def _imu_rate(self, now_s: float):
        stream = self._imu_stream
        interval_s, self._last_report_s = max(now_s - self._last_report_s, 1e-9), now_s
        if stream is None:
            return None, 0.0
        samples = stream.stats.samples
        rate_hz = (samples - self._imu_samples_at_last_report) / interval_s
        self._imu_samples_at_last_report = samples
        return stream.stats, rate_hz

    def _publish_anchor_positions(self, pipeline: SnifferPipeline) -> None:
        positions = pipeline.anchor_positions()
        if self._anchors_publisher is None or not self._streaming or positions == self._published_anchors:
            return
        ids = sorted(positions)
        constellation = AnchorConstellation(self._settings["anchors_frame_id"], tuple(ids),
                                            [positions[i] for i in ids], source="LPP")
        self._anchors_publisher.publish(to_anchor_array(constellation, to_stamp(time.time())))
        self._published_anchors = positions


def main(args: list[str] | None = None) -> int:
    return spin_node(LpsDriverNode, args, start=LpsDriverNode.autostart)


if __name__ == "__main__":
    raise SystemExit(main())
