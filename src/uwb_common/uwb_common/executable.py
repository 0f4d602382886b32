"""Where every console script starts (each package's `executables.py`).

A stop signal that comes while a program is still importing (over a second of numpy, scipy
and rclpy here, more on a Pi) ends it quietly with status 0 — nothing has started that needs
stopping — instead of a KeyboardInterrupt traceback out of an import: a launch whose driver
fails at start-up stops its other nodes just then. The program's own `main()` then runs with
the handlers it found, and installs its own (rclpy's, `uwb_common.core.signals`).
"""

from __future__ import annotations

import importlib
import signal

from uwb_common.core.signals import STOP_SIGNALS, ignore_stop_signals


class Program:
    """A console script's entry point: `package.module:function`, imported with stop signals
    quiet, then called."""

    def __init__(self, target: str) -> None:
        self.module, _, self.function = target.partition(":")

    def __call__(self):
        stopped = False

        def stop_while_starting(_signal_number, _frame) -> None:
            nonlocal stopped
            stopped = True
            ignore_stop_signals()
            raise SystemExit(0)

        # A signal the program was started ignoring (a shell's background job) stays ignored.
        previous = {number: signal.getsignal(number) for number in STOP_SIGNALS}
        for number, handler in previous.items():
            if handler is not signal.SIG_IGN:
                signal.signal(number, stop_while_starting)
        try:
            main = getattr(importlib.import_module(self.module), self.function)
        except BaseException:
            # Raised inside a C extension's initialisation, the SystemExit comes out as an
            # ImportError ("initialization failed"): after a stop, any failure is the stop.
            if stopped:
                raise SystemExit(0) from None
            raise
        for number, handler in previous.items():
            signal.signal(number, handler)
        return main()
