"""A register-level model of the LSM9DS1 accelerometer/gyroscope, standing in for the I2C bus in tests.

It answers the three smbus2 calls the driver makes, decodes the full-scale bits from its
own table of the datasheet, and serves a sample set with `set_motion()`.
"""

from __future__ import annotations

import math
import struct

from uwb_common.core.imu import GRAVITY_M_S2

_WHO_AM_I, _CTRL_REG1_G, _OUT_X_L_G, _STATUS_REG, _CTRL_REG6_XL, _CTRL_REG8, _OUT_X_L_XL = (
    0x0F, 0x10, 0x18, 0x27, 0x20, 0x22, 0x28)
_ACCEL_G_BY_BITS = {0b00: 2, 0b01: 16, 0b10: 4, 0b11: 8}
_ACCEL_MG_PER_LSB = {2: 0.061, 4: 0.122, 8: 0.244, 16: 0.732}
_GYRO_DPS_BY_BITS = {0b00: 245, 0b01: 500, 0b11: 2000}
_GYRO_MDPS_PER_LSB = {245: 8.75, 500: 17.5, 2000: 70.0}


class Lsm9ds1RegisterModel:
    def __init__(self, address: int = 0x6B, who_am_i: int = 0x68) -> None:
        self.address = address
        self._who_am_i = who_am_i
        self.registers = bytearray(256)
        self.writes: list[tuple[int, int]] = []
        self._motion = ((0.0, 0.0, GRAVITY_M_S2), (0.0, 0.0, 0.0))
        self.closed = False
        self._reset()

    def _reset(self) -> None:
        self.registers[:] = bytes(256)
        self.registers[_WHO_AM_I] = self._who_am_i
        self.registers[_CTRL_REG8] = 0x04  # IF_ADD_INC after boot

    def set_motion(self, acceleration_m_s2: tuple[float, float, float], rate_rad_s: tuple[float, float, float]) -> None:
        self._motion = (acceleration_m_s2, rate_rad_s)

    def close(self) -> None:
        self.closed = True

    def _check(self, address: int) -> None:
        if self.closed:
            raise OSError(9, "Bad file descriptor")
        if address != self.address:
            raise OSError(121, "Remote I/O error")  # what smbus2 raises when nothing acknowledges

    def read_byte_data(self, i2c_addr: int, register: int) -> int:
        self._check(i2c_addr)
        if register == _STATUS_REG:
            return 0x03 if self.registers[_CTRL_REG1_G] >> 5 else 0x00
        return self.registers[register]

    def write_byte_data(self, i2c_addr: int, register: int, value: int) -> None:
        self._check(i2c_addr)
        self.writes.append((register, value))
        if register == _CTRL_REG8 and value & 0x01:  # SW_RESET
            self._reset()
            value &= ~0x01
        self.registers[register] = value

    def read_i2c_block_data(self, i2c_addr: int, register: int, length: int) -> list[int]:
        self._check(i2c_addr)
        self._latch_outputs()
        if not self.registers[_CTRL_REG8] & 0x04:  # no auto-increment: the same register again
            return [self.registers[register]] * length
        return list(self.registers[register:register + length])

    def _latch_outputs(self) -> None:
        acceleration, rate = self._motion
        accel_range = _ACCEL_G_BY_BITS[(self.registers[_CTRL_REG6_XL] >> 3) & 0b11]
        gyro_range = _GYRO_DPS_BY_BITS[(self.registers[_CTRL_REG1_G] >> 3) & 0b11]
        accel_lsb = _ACCEL_MG_PER_LSB[accel_range] * 1e-3 * GRAVITY_M_S2
        gyro_lsb = math.radians(_GYRO_MDPS_PER_LSB[gyro_range] * 1e-3)
        self.registers[_OUT_X_L_XL:_OUT_X_L_XL + 6] = _raw_vector(acceleration, accel_lsb)
        self.registers[_OUT_X_L_G:_OUT_X_L_G + 6] = _raw_vector(rate, gyro_lsb)


def _raw_vector(values: tuple[float, float, float], per_lsb: float) -> bytes:
    return struct.pack("<3h", *(max(-32768, min(32767, round(value / per_lsb))) for value in values))
