"""The LSM9DS1 driver configures the chip as asked and reports SI units (against the register model)."""

import math

import pytest

from lps_driver.core.lsm9ds1 import CTRL_REG1_G, CTRL_REG6_XL, ImuConfig, Lsm9ds1
from lps_driver.emulator.lsm9ds1_model import Lsm9ds1RegisterModel
from uwb_common.core.errors import ConfigurationError


def configured(config: ImuConfig) -> tuple[Lsm9ds1, Lsm9ds1RegisterModel]:
    model = Lsm9ds1RegisterModel(address=config.address)
    imu = Lsm9ds1(model, config)
    imu.configure()
    return imu, model


def test_default_configuration_runs_at_476_hz_with_4_g_and_500_dps():
    _, model = configured(ImuConfig())
    assert model.registers[CTRL_REG1_G] == (5 << 5) | (0b01 << 3)
    assert model.registers[CTRL_REG6_XL] == (5 << 5) | (0b10 << 3)


def test_samples_are_converted_to_si_units():
    imu, model = configured(ImuConfig(accel_range_g=8, gyro_range_dps=2000))
    model.set_motion((0.5, -1.0, 9.80665), (0.1, -0.2, math.radians(90)))
    sample = imu.read()
    assert sample.linear_acceleration_m_s2 == pytest.approx((0.5, -1.0, 9.80665), abs=0.003)
    assert sample.angular_velocity_rad_s == pytest.approx((0.1, -0.2, math.radians(90)), abs=0.0013)


def test_data_ready_once_configured():
    imu, _ = configured(ImuConfig())
    assert imu.data_ready()


def test_wrong_chip_is_refused_naming_the_address():
    imu = Lsm9ds1(Lsm9ds1RegisterModel(who_am_i=0x3D), ImuConfig())
    with pytest.raises(ConfigurationError, match="0x6b: WHO_AM_I is 0x3d"):
        imu.configure()


def test_unsupported_rate_is_refused_with_the_choices():
    with pytest.raises(ConfigurationError, match="choose one of"):
        ImuConfig(rate_hz=400.0)


def test_variance_includes_the_quantisation_of_the_range():
    wide, narrow = ImuConfig(accel_range_g=16), ImuConfig(accel_range_g=2)
    assert wide.accel_variance_m2_s4(0.0) > narrow.accel_variance_m2_s4(0.0) > 0.0
    assert narrow.gyro_variance_rad2_s2(0.01) == pytest.approx(1e-4, rel=0.01)
