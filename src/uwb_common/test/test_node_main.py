"""spin_node's stops: the stop is the main thread's alone."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time

from uwb_common.ros.node_main import CLEAN_UP_STUCK_AFTER_S

# A node whose context says which thread shut it down.
NODE_TELLING_WHO_SHUT_IT_DOWN = textwrap.dedent("""
    import threading
    from rclpy.node import Node
    from uwb_common.ros import node_main

    def make_node():
        node = Node("shutdown_witness")
        node.context.on_shutdown(lambda: print("shut down by", threading.current_thread().name, flush=True))
        print("spinning", flush=True)
        return node

    raise SystemExit(node_main.spin_node(make_node, ["--ros-args"]))
""")


def test_a_ctrl_c_pressed_twice_shuts_the_context_down_in_the_main_thread_once():
    # rclpy's own handlers would shut the context down from rclpy's thread, racing the clean-up,
    # and the context's on-shutdown callbacks would never run.
    node = subprocess.Popen([sys.executable, "-c", NODE_TELLING_WHO_SHUT_IT_DOWN], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        assert node.stdout.readline().strip() == "spinning"
        time.sleep(0.3)  # into the executor's wait
        node.send_signal(signal.SIGINT)
        time.sleep(0.05)
        node.send_signal(signal.SIGINT)
        output, _ = node.communicate(timeout=10)
    finally:
        node.kill()
    assert node.returncode == 0, output
    assert output.splitlines() == ["shut down by MainThread"], output


# A node whose clean-up never ends.
NODE_STUCK_IN_ITS_CLEAN_UP = textwrap.dedent("""
    import time
    from rclpy.node import Node
    from uwb_common.ros import node_main

    class StuckNode(Node):
        def destroy_node(self):
            while True:
                time.sleep(0.1)

    def make_node():
        node = StuckNode("stuck_witness")
        print("spinning", flush=True)
        return node

    raise SystemExit(node_main.spin_node(make_node, ["--ros-args"]))
""")


def test_a_clean_up_that_hangs_ends_with_status_1_and_the_stack_where_it_hung():
    node = subprocess.Popen([sys.executable, "-c", NODE_STUCK_IN_ITS_CLEAN_UP], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        assert node.stdout.readline().strip() == "spinning"
        time.sleep(0.3)  # into the executor's wait
        node.send_signal(signal.SIGINT)
        stopped_at_s = time.monotonic()
        output, _ = node.communicate(timeout=CLEAN_UP_STUCK_AFTER_S + 10)
        took_s = time.monotonic() - stopped_at_s
    finally:
        node.kill()
    assert node.returncode == 1, output
    assert "in destroy_node" in output, output
    assert CLEAN_UP_STUCK_AFTER_S <= took_s < CLEAN_UP_STUCK_AFTER_S + 2.0, f"ended {took_s:.2f} s after the stop"


# A node whose timer callback takes most of the time, spun by the EventsExecutor (which logs a
# callback's exception as FATAL, with where it was raised).
NODE_BUSY_IN_ITS_CALLBACKS = textwrap.dedent("""
    import time
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from uwb_common.ros import node_main

    def make_node():
        node = Node("busy_witness")
        node.create_timer(0.01, lambda: time.sleep(0.009))
        print("spinning", flush=True)
        return node

    raise SystemExit(node_main.spin_node(make_node, ["--ros-args"], make_executor=EventsExecutor))
""")


def test_a_stop_that_comes_inside_a_callback_ends_the_spin_after_it():
    node = subprocess.Popen([sys.executable, "-c", NODE_BUSY_IN_ITS_CALLBACKS], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        assert node.stdout.readline().strip() == "spinning"
        time.sleep(0.3)  # into the callbacks
        node.send_signal(signal.SIGINT)
        output, _ = node.communicate(timeout=2.0)
    finally:
        node.kill()
    assert node.returncode == 0, output
    assert output == "", output
