"""lps_driver_node publishes the LSM9DS1 as sensor_msgs/Imu in SI units with covariances (register model on I2C)."""

import contextlib
import math
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Imu

from lps_driver.core.lsm9ds1 import CTRL_REG1_G, ODR_CODES_HZ
from lps_driver.emulator.lsm9ds1_model import Lsm9ds1RegisterModel
from lps_driver.ros.lps_driver_node import LpsDriverNode
from uwb_common.core.errors import ConfigurationError


@pytest.fixture
def model():
    model = Lsm9ds1RegisterModel()
    model.set_motion((0.1, -0.2, 9.81), (0.01, 0.02, math.radians(30)))
    return model


@contextlib.contextmanager
def running_driver(tmp_path, model, **parameters):
    """A driver in this process whose I2C bus is `model` (and whose port does not exist), and its executor."""
    context = Context()
    rclpy.init(context=context)
    overrides = [Parameter(name, value=value)
                 for name, value in {"port": str(tmp_path / "no_device"), **parameters}.items()]
    node = executor = None
    try:
        # A namespace of its own: later system tests in this process call the installed node's
        # /lps_driver_node/change_state, which this node's (destroyed) services must not shadow.
        node = LpsDriverNode(open_i2c_bus=lambda bus: model, context=context, namespace="in_process_test",
                             parameter_overrides=overrides)
        node.autostart()
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        yield node, executor
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def spin_until(executor, condition, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        executor.spin_once(timeout_sec=0.05)


@pytest.fixture
def driver(tmp_path, model):
    with running_driver(tmp_path, model, imu_accel_range_g=2, imu_rate_hz=238.0) as driver:
        yield driver


@pytest.fixture
def imu_messages(driver):
    node, executor = driver
    received = []
    node.create_subscription(Imu, "imu", received.append, qos_profile_sensor_data)
    spin_until(executor, lambda: len(received) >= 50)
    return received


def test_imu_is_in_si_units(imu_messages):
    message = imu_messages[-1]
    assert (message.linear_acceleration.x, message.linear_acceleration.z) == pytest.approx((0.1, 9.81), abs=0.001)
    assert message.angular_velocity.z == pytest.approx(math.radians(30), abs=0.001)
    assert message.header.frame_id == "imu_link"


def test_imu_has_no_orientation_and_diagonal_covariances(imu_messages):
    message = imu_messages[0]
    assert message.orientation_covariance[0] == -1.0
    accel, gyro = message.linear_acceleration_covariance, message.angular_velocity_covariance
    assert accel[0] == accel[4] == accel[8] == pytest.approx(0.02**2, rel=0.01)
    assert gyro[0] == pytest.approx(0.002**2, rel=0.01)
    assert accel[1] == gyro[1] == 0.0


def test_imu_rate_parameter_sets_the_chip_data_rate(driver, model):
    assert model.registers[CTRL_REG1_G] >> 5 == ODR_CODES_HZ[238.0]


def test_imu_is_published_no_faster_than_the_data_rate(imu_messages):
    # A lower bound would measure the machine's load (how fast the polls arrive is tested on
    # a simulated clock in test_imu_stream); a poll is never early, so this bound holds however busy.
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in imu_messages]
    rate_hz = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    assert rate_hz < 238 * 1.1


def test_cleanup_releases_the_i2c_bus(driver, model):
    node, _ = driver
    assert not model.closed
    node.trigger_deactivate()
    node.trigger_cleanup()
    assert model.closed


def test_constructing_the_node_opens_no_device(tmp_path):
    context = Context()
    rclpy.init(context=context)
    opened_buses = []
    try:
        node = LpsDriverNode(open_i2c_bus=opened_buses.append, context=context, namespace="in_process_test",
                             parameter_overrides=[Parameter("port", value=str(tmp_path / "no_device"))])
        assert opened_buses == []
        assert not any(publisher.topic_name.endswith(("/tdoa", "/imu")) for publisher in node.publishers)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_configure_failure_names_the_chip_and_releases_the_i2c_bus(tmp_path):
    wrong_chip = Lsm9ds1RegisterModel(who_am_i=0x3D)
    with pytest.raises(ConfigurationError, match="WHO_AM_I is 0x3d"), running_driver(tmp_path, wrong_chip):
        pass
    assert wrong_chip.closed


def test_imu_rate_in_diagnostics_starts_afresh_after_cleanup_and_configure(tmp_path, model):
    rates = []

    def on_diagnostics(array):
        rates.extend(float(value.value) for status in array.status
                     if status.name == "/in_process_test/lps_driver_node: imu"  # named after the node
                     for value in status.values if value.key == "rate (Hz)")

    with running_driver(tmp_path, model, diagnostics_period_s=0.05) as (node, executor):
        node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 10)
        spin_until(executor, lambda: len(rates) >= 5)  # the old stream's count has grown
        node.trigger_deactivate()
        node.trigger_cleanup()
        model.closed = False  # the same chip, opened again
        node.trigger_configure()
        node.trigger_activate()
        rates.clear()
        spin_until(executor, lambda: len(rates) >= 2)
        assert min(rates) >= 0.0


def test_i2c_address_outside_the_chip_choices_is_refused_in_hex(tmp_path, model):
    with pytest.raises(ConfigurationError, match="i2c_address' = 80: choose one of 0x6a, 0x6b"), \
            running_driver(tmp_path, model, i2c_address=0x50):
        pass
