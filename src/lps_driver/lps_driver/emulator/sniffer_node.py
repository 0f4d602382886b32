"""What the LPS node firmware does with each received packet in sniffer mode.

Until the host sends `b` it prints text lines; after that it writes binary frames. Each
time the port appears it writes its boot banner. Optional faults: garbage bytes between
frames, frames cut short, as a slow host or a noisy USB link produces them, and one byte of
a frame overwritten (the framing has no checksum: such a frame still parses).
"""

from __future__ import annotations

import random

from lps_driver.core.serial_link import BINARY_MODE_COMMAND
from lps_driver.emulator.packets import text_line
from lps_driver.emulator.pty_device import PtyDevice
from lps_driver.emulator.radio import Reception

BOOT_BANNER = (
    b"\r\n==================== LPS node ====================\r\n"
    b"Configuration loaded from eeprom\r\n"
    b"uwb: Using DW1000 (id 0xDECA0130)\r\n"
    b"Mode: Sniffer\r\n"
    b"Press 'h' for help.\r\n"
)


class SnifferNodeEmulator:
    def __init__(self, device: PtyDevice, garbage_probability: float = 0.0, cut_probability: float = 0.0,
                 boot_banner: bool = True, seed: int = 0, corrupt_probability: float = 0.0) -> None:
        self.device = device
        self._garbage_probability = garbage_probability
        self._cut_probability = cut_probability
        self._corrupt_probability = corrupt_probability
        self._boot_banner = boot_banner
        self._random = random.Random(seed)
        self.binary_mode = False
        self.power_on()

    def power_on(self) -> None:
        """The port (re)appeared: the node has reset, binary mode is off again."""
        self.binary_mode = False
        if self._boot_banner:
            self.device.write(BOOT_BANNER)

    def replug(self) -> None:
        self.device.replug()
        self.power_on()

    def emit(self, reception: Reception) -> bool:
        """Send one received packet to the host; True when a complete binary frame went out."""
        self.read_host_commands()
        if not self.binary_mode:
            self.device.write(text_line(reception.rx_timestamp_ticks, reception.anchor_id, reception.destination_id,
                                        reception.payload))
            return False
        if self._random.random() < self._garbage_probability:
            self.device.write(self._random.randbytes(self._random.randint(1, 40)))
        frame = reception.sniffer_frame()
        if self._random.random() < self._corrupt_probability:
            corrupted = bytearray(frame)
            corrupted[self._random.randrange(len(frame))] = self._random.randrange(256)
            frame = bytes(corrupted)
        if self._random.random() < self._cut_probability:
            self.device.write(frame[:self._random.randrange(1, len(frame))])
            return False
        return self.device.write(frame) == len(frame)

    def read_host_commands(self) -> None:
        """Take in what the host sent: `b` switches to binary frames."""
        if BINARY_MODE_COMMAND in self.device.read_from_host():
            self.binary_mode = True
