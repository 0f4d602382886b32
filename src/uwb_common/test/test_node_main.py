"""spin_node's stops: the stop is the main thread's alone."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time

from uwb_common.ros.node_main import CLEAN_UP_STUCK_AFTER_S


def start_node(node_lines: str, spin_arguments: str = "", wait_for: str = "spinning") -> subprocess.Popen:
    """A program that runs `spin_node(make_node, ...)`, where `node_lines` make `node` (with
    time, threading, Node and EventsExecutor imported), once it printed `wait_for` ("spinning":
    once it is spinning)."""
    script = textwrap.dedent("""
        import threading
        import time
        from rclpy.experimental import EventsExecutor
        from rclpy.node import Node
        from uwb_common.ros import node_main

        def make_node():
        {node_lines}
            print("spinning", flush=True)
            return node

        raise SystemExit(node_main.spin_node(make_node, ["--ros-args"]{spin_arguments}))
    """).format(node_lines=textwrap.indent(textwrap.dedent(node_lines), "    "), spin_arguments=spin_arguments)
    node = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    assert node.stdout.readline().strip() == wait_for, node.stdout.read()
    if wait_for == "spinning":
        time.sleep(0.3)  # into the executor
    return node


def test_a_ctrl_c_pressed_twice_shuts_the_context_down_in_the_main_thread_once():
    # rclpy's own handlers would shut the context down from rclpy's thread, racing the clean-up,
    # and the context's on-shutdown callbacks would never run.
    node = start_node("""
        node = Node("shutdown_witness")
        node.context.on_shutdown(lambda: print("shut down by", threading.current_thread().name, flush=True))
    """)
    try:
        node.send_signal(signal.SIGINT)
        time.sleep(0.05)
        node.send_signal(signal.SIGINT)
        output, _ = node.communicate(timeout=10)
    finally:
        node.kill()
    assert node.returncode == 0, output
    assert output.splitlines() == ["shut down by MainThread"], output


def test_a_clean_up_that_hangs_ends_with_status_1_and_the_stack_where_it_hung():
    node = start_node("""
        class StuckNode(Node):
            def destroy_node(self):
                while True:
                    time.sleep(0.1)

        node = StuckNode("stuck_witness")
    """)
    try:
        node.send_signal(signal.SIGINT)
        stopped_at_s = time.monotonic()
        output, _ = node.communicate(timeout=CLEAN_UP_STUCK_AFTER_S + 10)
        took_s = time.monotonic() - stopped_at_s
    finally:
        node.kill()
    assert node.returncode == 1, output
    assert "in destroy_node" in output, output
    assert CLEAN_UP_STUCK_AFTER_S <= took_s < CLEAN_UP_STUCK_AFTER_S + 2.0, f"ended {took_s:.2f} s after the stop"


def test_a_stop_that_comes_inside_a_callback_ends_the_spin_after_it():
    # The EventsExecutor logs a callback's exception as FATAL, with where it was raised.
    node = start_node("""
        node = Node("busy_witness")
        node.create_timer(0.01, lambda: time.sleep(0.009))
    """, spin_arguments=", make_executor=EventsExecutor")
    try:
        node.send_signal(signal.SIGINT)
        output, _ = node.communicate(timeout=2.0)
    finally:
        node.kill()
    assert node.returncode == 0, output
    assert output == "", output


def test_a_stop_while_the_node_is_built_waits_for_it_then_ends_the_node():
    # Interrupted, a constructor leaves a half-built object whose __del__ prints a traceback (an
    # rclpy RcutilsLogger did, in the clean-clone CI of 9c99919).
    node = start_node("""
        class Witness:
            def __init__(self):
                print("building", flush=True)
                time.sleep(1.0)
                self.built = True

            def __del__(self):
                assert self.built

        witness = Witness()
        node = Node("build_witness")
    """, wait_for="building")
    try:
        node.send_signal(signal.SIGINT)
        stopped_at_s = time.monotonic()
        output, _ = node.communicate(timeout=5.0)
        took_s = time.monotonic() - stopped_at_s
    finally:
        node.kill()
    assert node.returncode == 0, output
    assert output.splitlines() == ["spinning"], output
    assert took_s < 2.0, f"ended {took_s:.2f} s after the stop"
