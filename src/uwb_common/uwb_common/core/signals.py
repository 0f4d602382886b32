"""Stopping a command-line program on SIGINT or SIGTERM, once.

A terminal's Ctrl-C reaches the whole process group and is often pressed twice; systemd and
`ros2 launch` send SIGTERM and then SIGINT. The first signal raises KeyboardInterrupt where
the program is; later ones are ignored, so the clean-up it started (stopping worker
processes, removing partial outputs) is not itself interrupted.
"""

from __future__ import annotations

import contextlib
import signal

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def ignore_stop_signals() -> None:
    """SIGINT and SIGTERM ignored from now on: a clean-up under way runs to its end."""
    for signal_number in STOP_SIGNALS:
        signal.signal(signal_number, signal.SIG_IGN)


def _interrupt_once(_signal_number, _frame) -> None:
    ignore_stop_signals()
    raise KeyboardInterrupt


def stop_on_first_signal() -> None:
    """SIGINT and SIGTERM raise KeyboardInterrupt once; any signal after it is ignored."""
    for signal_number in STOP_SIGNALS:
        signal.signal(signal_number, _interrupt_once)


@contextlib.contextmanager
def stop_signals_deferred():
    """SIGINT and SIGTERM held back while the block runs and delivered at its end: a
    constructor they interrupt leaves a half-built object whose finaliser prints a traceback
    (rclpy's Executor does)."""
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
