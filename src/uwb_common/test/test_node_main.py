"""spin_node's stops: the stop is the main thread's alone."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time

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
