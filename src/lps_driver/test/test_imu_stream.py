"""The IMU stream polls at the data rate and survives I2C errors, counting them.

The polls are paced on a simulated clock: the counts then depend on the pacing alone, not on
how busy the machine running the tests is.
"""

import itertools
import threading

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


class SimulatedTime:
    """A monotonic clock that advances only when the stream waits; a stop is requested at `end_s`."""

    def __init__(self, end_s: float, max_waits: int = 100_000) -> None:
        self.now_s = 0.0
        self._end_s = end_s
        self._waits_left = max_waits  # a stream that stopped waiting must not spin this test forever

    def monotonic(self) -> float:
        return self.now_s

    def wait(self, timeout_s: float) -> bool:
        self._waits_left -= 1
        self.now_s += timeout_s
        return self.now_s >= self._end_s or self._waits_left == 0


def stream_for(bus, duration_s: float, rate_hz: float = 238.0):
    """Run a stream for `duration_s` of simulated time; its stats and each sample's stamp."""
    imu = Lsm9ds1(bus, ImuConfig(rate_hz=rate_hz))
    imu.configure()
    simulated = SimulatedTime(duration_s)
    samples = []
    stream = ImuStream(imu, lambda sample, stamp: samples.append(stamp), clock=simulated.monotonic,
                       monotonic=simulated.monotonic, wait=simulated.wait)
    stream.start()
    stream.stop()  # waits for the loop, which ends at `duration_s` of simulated time
    return stream, samples


POLLS_IN_HALF_A_SECOND = 0.5 * 238  # give or take the one at the boundary


def test_samples_arrive_at_the_data_rate():
    _, samples = stream_for(Lsm9ds1RegisterModel(), 0.5)
    assert abs(len(samples) - POLLS_IN_HALF_A_SECOND) <= 1
    assert all(abs(later - earlier - 1 / 238) < 1e-9 for earlier, later in itertools.pairwise(samples))


def test_bus_errors_are_counted_and_streaming_goes_on():
    stream, samples = stream_for(FlakyBus(), 0.5)
    assert abs(stream.stats.bus_errors + len(samples) - POLLS_IN_HALF_A_SECOND) <= 1  # each poll reads or fails
    assert stream.stats.bus_errors > POLLS_IN_HALF_A_SECOND / 3 and len(samples) > POLLS_IN_HALF_A_SECOND / 3
    assert "Remote I/O error" in stream.stats.last_error


def test_stop_ends_a_stream_waiting_on_the_real_clock():
    imu = Lsm9ds1(Lsm9ds1RegisterModel(), ImuConfig(rate_hz=14.9))
    imu.configure()
    stream = ImuStream(imu, lambda sample, stamp: None)
    stream.start()
    stopped = threading.Thread(target=stream.stop)
    stopped.start()
    stopped.join(timeout=5.0)
    assert not stopped.is_alive()
