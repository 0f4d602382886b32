"""The `main()` every node executable shares: init, build, start, spin, shut down cleanly."""

from __future__ import annotations

import sys
from collections.abc import Callable

import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node

from uwb_common.core.errors import ConfigurationError
from uwb_common.core.signals import ignore_stop_signals, stop_on_first_signal, stop_signals_deferred

EXIT_CONFIGURATION_ERROR = 2
# spin_once in a loop instead of spin(): rclpy 7.1's EventsExecutor.spin() busy-waits at 100%
# of a core and never sees Ctrl-C, its spin_once(timeout) sleeps; and the loop re-checks
# the context at least this often (s) whatever the executor.
_SPIN_TIMEOUT_S = 0.1


def spin_node(make_node: Callable[[], Node], args: list[str] | None = None,
              start: Callable[[Node], None] | None = None,
              make_executor: Callable[[], Executor] = SingleThreadedExecutor) -> int:
    """Run one node until Ctrl-C or shutdown; a configuration error exits with status 2.

    `make_node` only builds the node (no devices opened, nothing started); `start(node)`,
    when given, activates it (opens ports, starts threads) before spinning. A configuration
    error from either is printed as one line naming the problem, not a traceback.
    """
    try:
        if not init_rclpy(args):
            return 0
    except _rclpy.RCLError as error:  # a params file missing or not valid YAML, an incomplete --ros-args option
        print(f"configuration error: cannot start: {_first_line(error)}", file=sys.stderr)
        return EXIT_CONFIGURATION_ERROR
    except _rclpy.UnknownROSArgsError as error:  # not an RCLError: e.g. `--ros-args bogus`
        print(f"configuration error: cannot start: unknown --ros-args argument(s) {error}", file=sys.stderr)
        return EXIT_CONFIGURATION_ERROR
    node = None
    executor = None
    try:
        try:
            node = make_node()
            if start is not None:
                start(node)
            # A stop signal inside Executor.__init__, or one that shut the context down before it
            # (an executor of a dead context fails half-built), leaves an executor whose __del__
            # prints a traceback: none comes while it is built, and none is built after one came.
            with stop_signals_deferred():
                if rclpy.ok():
                    executor = make_executor()
            if executor is not None:
                executor.add_node(node)
            while rclpy.ok():
                executor.spin_once(timeout_sec=_SPIN_TIMEOUT_S)
        except ConfigurationError as error:
            print(f"configuration error: {error}", file=sys.stderr)
            return EXIT_CONFIGURATION_ERROR
        except _rclpy.RCLError:
            if rclpy.ok():
                raise
            # SIGINT/SIGTERM shut the context down under the node being built or a callback a
            # worker thread was running.
    except (KeyboardInterrupt, ExternalShutdownException):
        pass  # also the same stop's KeyboardInterrupt, raised while its RCLError was handled
    finally:
        ignore_stop_signals()  # also a stop that came as an rclpy shutdown, not as a signal
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        shutdown_rclpy()
    return 0


def init_rclpy(args: list[str] | None) -> bool:
    """rclpy.init(args), False when a stop signal came during it (then shut down again).

    The stop signal often comes twice (a terminal's Ctrl-C and launch's SIGINT, systemd's
    SIGTERM and launch's): only the first interrupts, so the shutdown it starts runs to its
    end. rclpy's handlers, installed by init, shut the context down and then call these. A
    signal inside init waits for its end: interrupted, rcl's initialisation is left half done.
    """
    stop_on_first_signal()
    try:
        with stop_signals_deferred():
            rclpy.init(args=args)
    except KeyboardInterrupt:
        shutdown_rclpy()
        return False
    return True


def shutdown_rclpy() -> None:
    """rclpy.try_shutdown() after a node ran with rclpy's signal handlers, which shut the context
    down from rclpy's own thread: when that thread does it between try_shutdown's check and its
    shutdown, rcl says "already called" (a SIGTERM to a placement_node on the CI machine). Stop
    signals stay ignored: try_shutdown restores the handlers rclpy found at init."""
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
