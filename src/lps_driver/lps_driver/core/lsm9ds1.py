"""LSM9DS1 accelerometer and gyroscope over I2C (smbus2 or anything with the same three calls).

Configures output data rate and full scales, checks WHO_AM_I, and converts raw samples to
SI units (m/s², rad/s). The magnetometer is not used: the estimator fuses UWB, not heading.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Protocol

from uwb_common.core.errors import ConfigurationError
from uwb_common.core.imu import GRAVITY_M_S2

WHO_AM_I = 0x0F
WHO_AM_I_ACCEL_GYRO = 0x68
CTRL_REG1_G = 0x10
OUT_X_L_G = 0x18
CTRL_REG4 = 0x1E
CTRL_REG5_XL = 0x1F
CTRL_REG6_XL = 0x20
CTRL_REG8 = 0x22
STATUS_REG = 0x27
OUT_X_L_XL = 0x28

CTRL_REG8_SOFT_RESET = 0x05  # soft reset + address auto-increment
GYRO_AXES_ENABLED = 0x38  # CTRL_REG4: Zen_G, Yen_G, Xen_G
ACCEL_AXES_ENABLED = 0x38  # CTRL_REG5_XL: Zen_XL, Yen_XL, Xen_XL
STATUS_GYRO_READY = 0x02
STATUS_ACCEL_READY = 0x01

# Gyro ODR code (CTRL_REG1_G[7:5]) by rate; the accelerometer shares the gyro's rate when both run.
ODR_CODES_HZ = {14.9: 1, 59.5: 2, 119.0: 3, 238.0: 4, 476.0: 5, 952.0: 6}
# Full-scale code ([4:3]) and sensitivity per LSB.
ACCEL_SCALES_G = {2: (0b00, 0.061e-3), 4: (0b10, 0.122e-3), 8: (0b11, 0.244e-3), 16: (0b01, 0.732e-3)}
GYRO_SCALES_DPS = {245: (0b00, 8.75e-3), 500: (0b01, 17.5e-3), 2000: (0b11, 70e-3)}

_THREE_INT16 = struct.Struct("<3h")


class I2cBus(Protocol):
    """The subset of smbus2.SMBus the driver uses."""

    def read_byte_data(self, i2c_addr: int, register: int) -> int: ...
    def write_byte_data(self, i2c_addr: int, register: int, value: int) -> None: ...
    def read_i2c_block_data(self, i2c_addr: int, register: int, length: int) -> list[int]: ...
    def close(self) -> None: ...


@dataclass(frozen=True)
class ImuConfig:
    address: int = 0x6B
    rate_hz: float = 476.0
    accel_range_g: int = 4
    gyro_range_dps: int = 500

    def __post_init__(self) -> None:
        if self.rate_hz not in ODR_CODES_HZ:
            raise ConfigurationError(f"LSM9DS1 rate {self.rate_hz} Hz: choose one of {sorted(ODR_CODES_HZ)}")
        if self.accel_range_g not in ACCEL_SCALES_G:
            raise ConfigurationError(f"LSM9DS1 accel range ±{self.accel_range_g} g: choose one of "
                                     f"{sorted(ACCEL_SCALES_G)}")
        if self.gyro_range_dps not in GYRO_SCALES_DPS:
            raise ConfigurationError(f"LSM9DS1 gyro range ±{self.gyro_range_dps} dps: choose one of "
                                     f"{sorted(GYRO_SCALES_DPS)}")

    @property
    def accel_m_s2_per_lsb(self) -> float:
        return ACCEL_SCALES_G[self.accel_range_g][1] * GRAVITY_M_S2

    @property
    def gyro_rad_s_per_lsb(self) -> float:
        return math.radians(GYRO_SCALES_DPS[self.gyro_range_dps][1])

    def accel_variance_m2_s4(self, noise_stddev_m_s2: float) -> float:
        """Sensor noise plus the quantisation of the configured range (one LSB, uniform)."""
        return noise_stddev_m_s2**2 + self.accel_m_s2_per_lsb**2 / 12.0

    def gyro_variance_rad2_s2(self, noise_stddev_rad_s: float) -> float:
        return noise_stddev_rad_s**2 + self.gyro_rad_s_per_lsb**2 / 12.0


@dataclass(frozen=True, slots=True)
class ImuSample:
    linear_acceleration_m_s2: tuple[float, float, float]
    angular_velocity_rad_s: tuple[float, float, float]


class Lsm9ds1:
    def __init__(self, bus: I2cBus, config: ImuConfig) -> None:
        self._bus = bus
        self.config = config

    def configure(self) -> None:
        """Check the chip, reset it and start both sensors at the configured rate and scales."""
        who = self._bus.read_byte_data(self.config.address, WHO_AM_I)
        if who != WHO_AM_I_ACCEL_GYRO:
            raise ConfigurationError(
                f"no LSM9DS1 accel/gyro at I2C address 0x{self.config.address:02x}: WHO_AM_I is 0x{who:02x}, "
                f"expected 0x{WHO_AM_I_ACCEL_GYRO:02x}")
        odr = ODR_CODES_HZ[self.config.rate_hz] << 5
        write = self._write
        write(CTRL_REG8, CTRL_REG8_SOFT_RESET)
        write(CTRL_REG4, GYRO_AXES_ENABLED)
        write(CTRL_REG5_XL, ACCEL_AXES_ENABLED)
        write(CTRL_REG1_G, odr | GYRO_SCALES_DPS[self.config.gyro_range_dps][0] << 3)
        write(CTRL_REG6_XL, odr | ACCEL_SCALES_G[self.config.accel_range_g][0] << 3)

    def close(self) -> None:
        self._bus.close()

    def data_ready(self) -> bool:
        status = self._bus.read_byte_data(self.config.address, STATUS_REG)
        return status & (STATUS_GYRO_READY | STATUS_ACCEL_READY) == STATUS_GYRO_READY | STATUS_ACCEL_READY

    def read(self) -> ImuSample:
        gyro = self._read_vector(OUT_X_L_G)
        accel = self._read_vector(OUT_X_L_XL)
        gyro_scale, accel_scale = self.config.gyro_rad_s_per_lsb, self.config.accel_m_s2_per_lsb
        return ImuSample(
            linear_acceleration_m_s2=(accel[0] * accel_scale, accel[1] * accel_scale, accel[2] * accel_scale),
            angular_velocity_rad_s=(gyro[0] * gyro_scale, gyro[1] * gyro_scale, gyro[2] * gyro_scale),
        )

    def _write(self, register: int, value: int) -> None:
        self._bus.write_byte_data(self.config.address, register, value)

    def _read_vector(self, register: int) -> tuple[int, int, int]:
        raw = self._bus.read_i2c_block_data(self.config.address, register, 6)
        return _THREE_INT16.unpack(bytes(raw))
