"""spin_node's stops: what a stop signal does while a node is being built."""

from __future__ import annotations

import subprocess
import sys
import textwrap

# A stop that came while the node was built: rclpy's handler shut the context down (the next
# rcl call raises RCLError), and the Python handler's KeyboardInterrupt is still pending; it is
# raised at the next bytecode, here taken to be spin_node's `rclpy.ok()` check of that RCLError
# (seen on the CI machine: lps_driver_node's lifecycle state machine, then a traceback).
STOP_WHILE_BUILDING = textwrap.dedent("""
    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from uwb_common.ros import node_main

    real_ok = rclpy.ok
    def make_node():
        rclpy.shutdown()
        calls = []
        def ok_interrupted(*args, **kwargs):
            if not calls:
                calls.append(1)
                raise KeyboardInterrupt
            return real_ok(*args, **kwargs)
        node_main.rclpy.ok = ok_interrupted
        raise _rclpy.RCLError("Failed to create lifecycle state machine: rcl node's context is invalid")
    raise SystemExit(node_main.spin_node(make_node, ["--ros-args"]))
""")


def test_a_stop_while_the_node_is_built_exits_0_without_a_traceback():
    result = subprocess.run([sys.executable, "-c", STOP_WHILE_BUILDING], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr
