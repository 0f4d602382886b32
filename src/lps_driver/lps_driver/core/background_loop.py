"""A loop in a daemon thread of its own, started and stopped from another thread."""

from __future__ import annotations

import threading
from collections.abc import Callable


class BackgroundLoop:
    """Runs `body()` in a thread named `name`; `body` returns when `stopping` is set."""

    def __init__(self, name: str, body: Callable[[], None]) -> None:
        self._name = name
        self._body = body
        self.stopping = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        self.stopping.clear()
        self._thread = threading.Thread(target=self._body, name=self._name, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Ask the loop to end and wait until it has."""
        self.stopping.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
