"""The IMU stream polls at the data rate and survives I2C errors, counting them."""

import time

from lps_driver.core.imu_stream import ImuStream
from lps_driver.core.lsm9ds1 import ImuConfig, Lsm9ds1
from lps_driver.emulator.lsm9ds1_model import Lsm9ds1RegisterModel


class FlakyBus(Lsm9ds1RegisterModel):
    """Every third block read fails as a disturbed I2C bus does."""

    reads = 0

    def read_i2c_block_data(self, i2c_addr, register, length):
        self.reads += 1
        if self.reads % 3 == 0:
            raise OSError(121, "Remote I/O error")
        return super().read_i2c_block_data(i2c_addr, register, length)


def stream_for(bus, duration_s: float, rate_hz: float = 238.0):
    imu = Lsm9ds1(bus, ImuConfig(rate_hz=rate_hz))
    imu.configure()
    samples = []
    stream = ImuStream(imu, lambda sample, stamp: samples.append(stamp))
    stream.start()
    time.sleep(duration_s)
    stream.stop()
    return stream, samples


def test_samples_arrive_at_the_data_rate():
    _, samples = stream_for(Lsm9ds1RegisterModel(), 0.5)
    assert 0.5 * 238 * 0.6 < len(samples) <= 0.5 * 238 + 2


def test_bus_errors_are_counted_and_streaming_goes_on():
    stream, samples = stream_for(FlakyBus(), 0.5)
    assert stream.stats.bus_errors > 10
    assert len(samples) > 10
    assert "Remote I/O error" in stream.stats.last_error
