"""Stopping a command-line program on SIGINT or SIGTERM, once.

A terminal's Ctrl-C reaches the whole process group and is often pressed twice; systemd and
`ros2 launch` send SIGTERM and then SIGINT. The first signal raises KeyboardInterrupt where
the program is; later ones are ignored, so the clean-up it started (stopping worker
processes, removing partial outputs) is not itself interrupted. A loop that must end between
two steps instead (a real-time player, a recorder) waits on a `SignalRequest`.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import select
import signal

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _ignore(_signal_number, _frame) -> None:
    """A handler that does nothing. Not SIG_IGN while the program runs: rclpy's handler passes a
    signal on from its own thread after it has shut the context down, and CPython, finding
    SIG_IGN for a signal so marked, prints "Signal 15 ignored due to race condition" with a
    traceback (CI, eskf_node and play, SIGTERM then SIGINT)."""


def _ignore_until_the_end() -> None:
    """SIG_IGN from the interpreter's exit on: CPython resets every Python handler to SIG_DFL
    as it finalises, and a second Ctrl-C then would end the process by the signal (−2)."""
    for signal_number in STOP_SIGNALS:
        signal.signal(signal_number, signal.SIG_IGN)


def ignore_stop_signals() -> None:
    """SIGINT and SIGTERM ignored from now on: a clean-up under way runs to its end."""
    for signal_number in STOP_SIGNALS:
        signal.signal(signal_number, _ignore)
    atexit.unregister(_ignore_until_the_end)  # registered once, however often this is called
    atexit.register(_ignore_until_the_end)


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


class SignalRequest:
    """What signals asked for, told by their handler without a lock: `reason` names the first
    one, `wait` wakes when it comes, `take` says whether any came since it last asked.

    A threading.Event cannot be set from a signal handler: the handler runs in the main thread
    between two bytecodes, possibly inside Event.wait while that holds the Event's lock, and
    set() then waits for that lock forever (4 of 100 SIGINTs to a loop of short waits hung it,
    here). The handler only counts, names and writes a byte to a pipe `wait` selects on.
    """

    def __init__(self) -> None:
        self.reason: str | None = None  # also set by the program for its own reasons (a limit)
        self._signals = self._taken = 0
        self._wake_read, self._wake_write = os.pipe()
        for descriptor in (self._wake_read, self._wake_write):
            os.set_blocking(descriptor, False)

    def listen(self, signal_numbers=STOP_SIGNALS) -> SignalRequest:
        for signal_number in signal_numbers:
            signal.signal(signal_number, self._on_signal)
        return self

    def _on_signal(self, signal_number: int, _frame) -> None:
        self.reason = self.reason or signal.Signals(signal_number).name
        self._signals += 1
        with contextlib.suppress(BlockingIOError):  # a byte already waits: wait wakes anyway
            os.write(self._wake_write, b"\0")

    def is_set(self) -> bool:
        return self.reason is not None

    def wait(self, timeout_s: float) -> bool:
        """Until a reason is given or `timeout_s` passed; whether one was. A signal interrupts
        the select, its handler writes the byte, and the select (resumed) returns at once."""
        if self.reason is None and timeout_s > 0:
            select.select([self._wake_read], [], [], timeout_s)
        return self.reason is not None

    def take(self) -> bool:
        """Whether a signal came since the last call (one action per burst of them)."""
        if self._signals == self._taken:
            return False
        self._taken = self._signals
        return True
