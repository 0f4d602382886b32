"""The USB serial link to the LPS node: open with DTR, switch to binary, read, reconnect.

Runs in its own thread so a slow or vanished device never blocks the ROS executor. On
every (re)open it asserts DTR (the node writes nothing without it; a pseudo-terminal
refuses the ioctl with ENOTTY, which is harmless) and sends the single byte `b`, which
switches the node to binary output and is lost at every node reset. It sends nothing else:
the node's other menu keys change its address, reset its configuration or enter DFU.
When the device disappears (USB unplug) the link closes it and retries with exponential
backoff until it is back.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import serial

from lps_driver.core.background_loop import BackgroundLoop

BINARY_MODE_COMMAND = b"b"


@dataclass(slots=True)
class LinkStats:
    connected: bool = False
    connects: int = 0
    disconnects: int = 0
    bytes_read: int = 0
    last_error: str = ""


class SerialLink:
    """Reads `port` in a background thread and hands each chunk with its host read time to `on_data`.

    `on_data(chunk, host_time_s)` runs on the link's thread; `on_connect()` runs after each
    successful open, before the first chunk, so the consumer can drop state of the old session.
    """

    def __init__(
        self,
        port: str,
        on_data: Callable[[bytes, float], None],
        on_connect: Callable[[], None] = lambda: None,
        read_timeout_s: float = 0.05,
        backoff_initial_s: float = 0.1,
        backoff_max_s: float = 2.0,
        clock: Callable[[], float] = time.time,
    ) -> None:
        self.port = port
        self._on_data = on_data
        self._on_connect = on_connect
        self._read_timeout_s = read_timeout_s
        self._backoff_initial_s = backoff_initial_s
        self._backoff_max_s = backoff_max_s
        self._clock = clock
        self._loop = BackgroundLoop(f"serial {port}", self._run)
        self._stop = self._loop.stopping
        self.stats = LinkStats()

    def start(self) -> None:
        self._loop.start()

    def stop(self) -> None:
        self._loop.stop()

    def _run(self) -> None:
        backoff_s = self._backoff_initial_s
        while not self._stop.is_set():
            device = self._open()
            if device is None:
                self._stop.wait(backoff_s)
                backoff_s = min(2.0 * backoff_s, self._backoff_max_s)
                continue
            backoff_s = self._backoff_initial_s
            self._stream(device)

    def _open(self) -> serial.Serial | None:
        # Exclusive: a second reader would steal bytes from this one and cut frames.
        device = serial.Serial(timeout=self._read_timeout_s, exclusive=True)
        device.port = self.port
        # Applied by open(), which ignores the ENOTTY of a pseudo-terminal (it has no modem lines).
        device.dtr = True
        try:
            device.open()
        except (serial.SerialException, OSError) as error:
            self.stats.last_error = f"open {self.port}: {error}"
            return None
        try:
            device.write(BINARY_MODE_COMMAND)
        except (serial.SerialException, OSError) as error:
            device.close()
            self.stats.last_error = f"write to {self.port}: {error}"
            return None
        self.stats.connected = True
        self.stats.connects += 1
        self._on_connect()
        return device

    def _stream(self, device: serial.Serial) -> None:
        try:
            while not self._stop.is_set():
                chunk = device.read(max(1, device.in_waiting))
                if chunk:
                    self.stats.bytes_read += len(chunk)
                    self._on_data(chunk, self._clock())
        except (serial.SerialException, OSError) as error:
            self.stats.last_error = f"read {self.port}: {error}"
            self.stats.disconnects += 1
        finally:
            self.stats.connected = False
            device.close()
