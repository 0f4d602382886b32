"""The emulated node's USB port: a pseudo-terminal behind a stable path that can be unplugged.

The driver opens `link_path` (a symlink to the pty's slave side) with pyserial, exactly as
it would open /dev/ttyACM0. Writes are non-blocking and what does not fit is dropped, as
the node's TX queue drops bytes when the host reads too slowly. `replug()` closes the pty
(the driver sees the device vanish) and creates a new one behind the same path.
"""

from __future__ import annotations

import errno
import os
import pathlib
import tty


class PtyDevice:
    def __init__(self, link_path: str | os.PathLike) -> None:
        self.link_path = pathlib.Path(link_path)
        self._master = -1
        self._slave = -1
        self._plug()

    def _plug(self) -> None:
        self._master, self._slave = os.openpty()
        # Raw from the start: the line discipline must not translate or echo binary frames.
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        temporary = self.link_path.with_name(self.link_path.name + ".new")
        temporary.unlink(missing_ok=True)
        temporary.symlink_to(os.ttyname(self._slave))
        os.replace(temporary, self.link_path)

    def unplug(self) -> None:
        for fd in (self._master, self._slave):
            if fd >= 0:
                os.close(fd)
        self._master = self._slave = -1

    def replug(self) -> None:
        self.unplug()
        self._plug()

    def close(self) -> None:
        self.unplug()
        self.link_path.unlink(missing_ok=True)

    def write(self, data: bytes) -> int:
        """Write what fits; returns how many bytes went out (the rest is dropped)."""
        try:
            return os.write(self._master, data)
        except BlockingIOError:
            return 0

    def read_from_host(self) -> bytes:
        """Bytes the driver sent, if any."""
        try:
            return os.read(self._master, 256)
        except BlockingIOError:
            return b""
        except OSError as error:
            if error.errno == errno.EIO:  # nobody has the port open
                return b""
            raise
