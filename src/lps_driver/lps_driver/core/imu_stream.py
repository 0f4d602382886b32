"""Poll the LSM9DS1 at its output data rate in a thread of its own and hand out SI samples."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from lps_driver.core.background_loop import BackgroundLoop
from lps_driver.core.lsm9ds1 import ImuSample, Lsm9ds1


@dataclass(slots=True)
class ImuStreamStats:
    samples: int = 0
    bus_errors: int = 0
    last_error: str = ""


class ImuStream:
    """Calls `on_sample(sample, host_time_s)` for each new sample; I2C errors are counted, not fatal.

    `clock` stamps the samples; `monotonic` and `wait(timeout_s) -> stop requested` pace the
    polls (by default the monotonic clock and the stop event), so a test can drive the pacing
    on a simulated clock.
    """

    def __init__(self, imu: Lsm9ds1, on_sample: Callable[[ImuSample, float], None],
                 clock: Callable[[], float] = time.time, monotonic: Callable[[], float] = time.monotonic,
                 wait: Callable[[float], bool] | None = None) -> None:
        self._imu = imu
        self._on_sample = on_sample
        self._clock = clock
        self._monotonic = monotonic
        self._period_s = 1.0 / imu.config.rate_hz
        self._loop = BackgroundLoop("lsm9ds1", self._run)
        self._wait = wait or self._loop.stopping.wait
        self.stats = ImuStreamStats()

    def start(self) -> None:
        self._loop.start()

    def stop(self) -> None:
        """Stop polling and release the I2C bus."""
        self._loop.stop()
        self._imu.close()

    def _run(self) -> None:
        next_poll_s = self._monotonic()
        while True:
            # Poll at the data rate; a late poll is not made up, so a busy host never bursts the bus.
            next_poll_s = max(next_poll_s + self._period_s, self._monotonic())
            if self._wait(max(0.0, next_poll_s - self._monotonic())):
                return
            self._poll()

    def _poll(self) -> None:
        try:
            if not self._imu.data_ready():
                return
            sample = self._imu.read()
        except OSError as error:
            self.stats.bus_errors += 1
            self.stats.last_error = str(error)
            return
        self.stats.samples += 1
        self._on_sample(sample, self._clock())
