"""A command line program stops on the first SIGINT/SIGTERM and ignores the ones after it."""

import subprocess
import sys

PROGRAM = """
import os, signal, time
from uwb_common.core.signals import stop_on_first_signal
stop_on_first_signal()
try:
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(5)
    print("not interrupted")
except KeyboardInterrupt:
    os.kill(os.getpid(), signal.SIGINT)  # a second Ctrl-C while cleaning up
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(0.2)
    print("cleaned up")
"""


def test_the_first_signal_interrupts_and_later_ones_leave_the_clean_up_alone():
    result = subprocess.run([sys.executable, "-c", PROGRAM], capture_output=True, text=True, timeout=30)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "cleaned up" and "Traceback" not in result.stderr


DEFERRED = """
import os, signal, time
from uwb_common.core.signals import stop_signals_deferred
try:
    with stop_signals_deferred():
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.2)
        print("built")
    time.sleep(5)
except KeyboardInterrupt:
    print("stopped after it")
"""


def test_a_signal_during_a_deferred_block_is_delivered_at_its_end():
    result = subprocess.run([sys.executable, "-c", DEFERRED], capture_output=True, text=True, timeout=30)
    assert result.stdout.split() == ["built", "stopped", "after", "it"], result.stderr


UNDER_RCLPY = """
import os, signal, time
import rclpy
from uwb_common.core.signals import stop_on_first_signal
stop_on_first_signal()
rclpy.init()
try:
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(5)
    print("not interrupted")
except KeyboardInterrupt:
    print("context down" if not rclpy.ok() else "context up")
    os.kill(os.getpid(), signal.SIGINT)  # launch's SIGINT after the terminal's
    time.sleep(0.2)
    print("cleaned up")
"""


def test_installed_before_rclpy_init_the_first_signal_shuts_rclpy_down_and_interrupts_once():
    """What every node's main relies on (uwb_common.ros.node_main): rclpy's handlers call the
    ones they found at init."""
    result = subprocess.run([sys.executable, "-c", UNDER_RCLPY], capture_output=True, text=True, timeout=30)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["context", "down", "cleaned", "up"], result.stderr
