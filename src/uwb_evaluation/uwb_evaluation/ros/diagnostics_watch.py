"""The counters one eskf_node reports on /diagnostics, as they arrive: how the evaluation knows
that a node has taken every input (a node behind real time takes them late) before it stops
the graph. A context, node and spinning thread of its own, so several flights run side by side
in one process and the caller's signal handling stays as it is."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from uwb_evaluation.core.node_counters import counters_of, node_reports

DIAGNOSTICS_TOPIC = "/diagnostics"
_SPIN_TIMEOUT_S = 0.1


class DiagnosticsWatch:
    """`with DiagnosticsWatch(node_name, namespace) as watch:` the latest counters of
    `node_name` ("/ns/eskf_node") while the block runs."""

    def __init__(self, node_name: str, namespace: str = "") -> None:
        self._node_name, self._namespace = node_name, f"/{namespace}" if namespace else "/"
        self._reports_seen = 0  # diagnostics of the node with its counters received so far
        self._counters: dict[str, int] | None = None
        self._changed = threading.Condition()
        self._stopping = threading.Event()

    def __enter__(self) -> DiagnosticsWatch:
        self._context = rclpy.Context()
        rclpy.init(args=[], context=self._context, signal_handler_options=SignalHandlerOptions.NO)
        self._node = rclpy.create_node("diagnostics_watch", namespace=self._namespace, context=self._context,
                                       start_parameter_services=False)
        self._node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_diagnostics, 50)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        self._thread = threading.Thread(target=self._spin, name=f"diagnostics of {self._node_name}", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *_) -> None:
        self._stopping.set()
        self._thread.join()
        self._executor.shutdown()
        self._node.destroy_node()
        rclpy.try_shutdown(context=self._context)

    def _spin(self) -> None:
        while not self._stopping.is_set():
            self._executor.spin_once(timeout_sec=_SPIN_TIMEOUT_S)

    def _on_diagnostics(self, message: DiagnosticArray) -> None:
        counters = counters_of(node_reports(message.status, self._node_name))
        if counters is not None:
            with self._changed:
                self._counters, self._reports_seen = counters, self._reports_seen + 1
                self._changed.notify_all()

    def wait_for(self, reached: Callable[[dict[str, int]], bool], timeout_s: float,
                 cancelled: threading.Event) -> dict[str, int] | None:
        """The node's counters from the first report after the one in which `reached` first
        held (so that whatever subscribes beside this watch has that report too); None when
        `timeout_s` passed or `cancelled` was set first."""
        deadline_s = time.monotonic() + timeout_s
        reached_in: int | None = None  # the report it held in
        with self._changed:
            while not cancelled.is_set():
                if reached_in is None and self._counters is not None and reached(self._counters):
                    reached_in = self._reports_seen
                if reached_in is not None and self._reports_seen > reached_in:
                    return self._counters
                remaining_s = deadline_s - time.monotonic()
                if remaining_s <= 0:
                    return None
                self._changed.wait(min(remaining_s, _SPIN_TIMEOUT_S))
        return None

    def wait_until_settled(self, names: tuple[str, ...], timeout_s: float,
                           cancelled: threading.Event) -> dict[str, int] | None:
        """The node's counters once two reports in a row agree on `names` (a node that has
        taken all its input stops counting it, however much of it was lost); None when
        `timeout_s` passed or `cancelled` was set first."""
        deadline_s = time.monotonic() + timeout_s
        with self._changed:
            previous, previous_seen = self._counters, self._reports_seen
            while not cancelled.is_set():
                if self._reports_seen != previous_seen:
                    if previous is not None and all(self._counters[name] == previous[name] for name in names):
                        return self._counters
                    previous, previous_seen = self._counters, self._reports_seen
                remaining_s = deadline_s - time.monotonic()
                if remaining_s <= 0:
                    return None
                self._changed.wait(min(remaining_s, _SPIN_TIMEOUT_S))
        return None

    @property
    def counters(self) -> dict[str, int] | None:
        """The latest counters reported (None before the first report)."""
        with self._changed:
            return self._counters
