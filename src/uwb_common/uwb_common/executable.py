"""Where every console script starts (each package's `executables.py`).

A stop signal that comes while a program is still importing (over a second of numpy, scipy
and rclpy here, more on a Pi) ends it at once with status 0 — nothing has started that
needs stopping — instead of a KeyboardInterrupt traceback out of an import: a launch whose
driver fails at start-up stops its other nodes just then. The program's own `main()` then
runs with the handlers it found, and installs its own (rclpy's, `uwb_common.core.signals`).
"""

from __future__ import annotations

import contextlib
import importlib
import os
import signal
import sys

from uwb_common.core.signals import STOP_SIGNALS


def _exit_at_once(_signal_number, _frame) -> None:
    # Not an exception: raised where the import happens to be, one can be swallowed (importlib's
    # module-lock callbacks print "Exception ignored" and go on) or turned into an ImportError
    # (a C extension's initialisation), and the program would then run on or fail.
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(0)


class Program:
    """A console script's entry point: `package.module:function`, imported with stop signals
    ending it at once, then called."""

    def __init__(self, target: str) -> None:
        self.module, _, self.function = target.partition(":")

    def __call__(self):
        # A signal the program was started ignoring (a shell's background job) stays ignored.
        previous = {number: signal.getsignal(number) for number in STOP_SIGNALS}
        for number, handler in previous.items():
            if handler is not signal.SIG_IGN:
                signal.signal(number, _exit_at_once)
        main = getattr(importlib.import_module(self.module), self.function)
        for number, handler in previous.items():
            signal.signal(number, handler)
        return main()
