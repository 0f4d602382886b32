"""The `main()` every node executable shares: init, build, start, spin, shut down cleanly."""

from __future__ import annotations

import faulthandler
import sys
from collections.abc import Callable

import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from uwb_common.core.errors import ConfigurationError
from uwb_common.core.exit_codes import EXIT_USAGE
from uwb_common.core.signals import SignalRequest, ignore_stop_signals, stop_on_first_signal, stop_signals_deferred

# spin_once in a loop instead of spin(): rclpy 7.1's EventsExecutor.spin() busy-waits at 100%
# of a core and never sees Ctrl-C, its spin_once(timeout) sleeps; and the loop re-checks
# the context at least this often (s) whatever the executor.
_SPIN_TIMEOUT_S = 0.1
# A clean-up that has not ended the process this long after the stop is stuck: a sound one
# takes a fraction of a second, the stop tests allow 2 s.
CLEAN_UP_STUCK_AFTER_S = 3.0


def spin_node(make_node: Callable[[], Node], args: list[str] | None = None,
              start: Callable[[Node], None] | None = None,
              make_executor: Callable[[], Executor] = SingleThreadedExecutor) -> int:
    """Run one node until Ctrl-C or shutdown; a configuration error exits with status 2.

    `make_node` only builds the node (no devices opened, nothing started); `start(node)`,
    when given, activates it (opens ports, starts threads) before spinning. A configuration
    error from either is printed as one line naming the problem, not a traceback.

    The stop is this thread's alone: rclpy's signal handlers are not installed. Theirs shut the
    context down from rclpy's own thread, racing this one's clean-up (rcl_shutdown from two
    threads at once; in the clean-clone CI of 2ca0bd0 an anchor_publisher, Ctrl-C'd twice,
    then ignored launch's SIGTERM until it was killed). The first stop signal waits while the
    node is built and started, and ends the spin once the executor's wait or callback returns
    (within `_SPIN_TIMEOUT_S` of an idle node); the clean-up shuts the context
    down first, so that a worker thread's long callback (a placement goal) sees it and ends,
    then the executor and the node.
    """
    try:
        if not init_rclpy(args, SignalHandlerOptions.NO):
            return 0
    except _rclpy.RCLError as error:  # a params file missing or not valid YAML, an incomplete --ros-args option
        print(f"configuration error: cannot start: {_first_line(error)}", file=sys.stderr)
        return EXIT_USAGE
    except _rclpy.UnknownROSArgsError as error:  # not an RCLError: e.g. `--ros-args bogus`
        print(f"configuration error: cannot start: unknown --ros-args argument(s) {error}", file=sys.stderr)
        return EXIT_USAGE
    node = None
    executor = None
    try:
        try:
            # A stop signal inside a constructor leaves a half-built object whose __del__ prints
            # a traceback (rclpy's Executor; an RcutilsLogger of a node being built, in the
            # clean-clone CI of 9c99919): none comes while the node, its start and the executor
            # are built (a fraction of a second). One that came meanwhile ends the spin before
            # it begins; from then on a stop ends the spin between two callbacks, never raised
            # inside one: the EventsExecutor logs a callback's KeyboardInterrupt as FATAL, with
            # where it was raised, before the spin ends (eskf_node in the clean-clone CI of
            # d35cd25).
            stop = SignalRequest()
            with stop_signals_deferred():
                node = make_node()
                if start is not None:
                    start(node)
                executor = make_executor()
                stop.listen()
            executor.add_node(node)
            while rclpy.ok() and not stop.is_set():
                executor.spin_once(timeout_sec=_SPIN_TIMEOUT_S)
        except ConfigurationError as error:
            print(f"configuration error: {error}", file=sys.stderr)
            return EXIT_USAGE
    except (KeyboardInterrupt, ExternalShutdownException):
        pass  # also a stop that came while a configuration error was printed
    finally:
        ignore_stop_signals()  # also a stop that came as an rclpy shutdown, not as a signal
        _end_a_stuck_clean_up()
        shutdown_rclpy()
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
    return 0


def _end_a_stuck_clean_up() -> None:
    """Every thread's stack to stderr and exit status 1 if the process is still there
    `CLEAN_UP_STUCK_AFTER_S` from now (until the interpreter finalises): a clean-up ignores
    later stop signals, so one that hangs would wait for a supervisor's SIGKILL, saying
    nothing of where it hung."""
    faulthandler.dump_traceback_later(CLEAN_UP_STUCK_AFTER_S, exit=True)


def init_rclpy(args: list[str] | None,
               signal_handler_options: SignalHandlerOptions = SignalHandlerOptions.ALL) -> bool:
    """rclpy.init(args), False when a stop signal came during it (then shut down again).

    The stop signal often comes twice (a terminal's Ctrl-C and launch's SIGINT, systemd's
    SIGTERM and launch's): only the first interrupts, so the shutdown it starts runs to its
    end. rclpy's handlers, where `signal_handler_options` installs them, shut the context down
    and then call these. A signal inside init waits for its end: interrupted, rcl's
    initialisation is left half done.
    """
    stop_on_first_signal()
    try:
        with stop_signals_deferred():
            rclpy.init(args=args, signal_handler_options=signal_handler_options)
    except KeyboardInterrupt:
        shutdown_rclpy()
        return False
    return True


def shutdown_rclpy() -> None:
    """rclpy.try_shutdown(), also after a program ran with rclpy's signal handlers (play), which
    shut the context down from rclpy's own thread: when that thread does it between
    try_shutdown's check and its shutdown, rcl says "already called" (a SIGTERM to a
    placement_node on the CI machine, when spin_node still installed them). Stop signals stay
    ignored: try_shutdown restores the handlers rclpy found at init."""
    try:
        rclpy.try_shutdown()
    except _rclpy.RCLError:
        if rclpy.ok():
            raise
    finally:
        ignore_stop_signals()


def _first_line(error: Exception) -> str:
    """rcl's message without its backtrace of C source locations."""
    return str(error).strip().splitlines()[0].split(", at /")[0]
