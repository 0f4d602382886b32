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
    deadline_s = time.monotonic() + 2.0  # rclpy shuts it down from its own thread: soon, not at once
    while rclpy.ok() and time.monotonic() < deadline_s:
        time.sleep(0.01)
    print("context down" if not rclpy.ok() else "context up")
    os.kill(os.getpid(), signal.SIGINT)  # launch's SIGINT after the terminal's
    time.sleep(0.2)
    print("cleaned up")
"""


def test_installed_before_rclpy_init_the_first_signal_shuts_rclpy_down_and_interrupts_once():
    """What every node's main relies on (uwb_common.ros.node_main): rclpy's handlers call the
    ones they found at init. (With the CPU short, the interrupt comes before the context is
    down: 5 of 5 runs here with three busy processes.)"""
    result = subprocess.run([sys.executable, "-c", UNDER_RCLPY], capture_output=True, text=True, timeout=30)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["context", "down", "cleaned", "up"], result.stderr


# A stop request signalled at random moments into a loop of short waits, many times over. With
# a threading.Event set by the handler, 4 of 100 such signals hung the loop here.
SIGNALLED_WHILE_WAITING = """
import os, random, signal, threading, time
from uwb_common.core.signals import SignalRequest
for trial in range(100):
    request = SignalRequest().listen([signal.SIGUSR1])
    threading.Timer(random.uniform(0.0, 0.002), os.kill, (os.getpid(), signal.SIGUSR1)).start()
    while not request.wait(0.00001):
        pass
    assert request.reason == "SIGUSR1" and request.take() and not request.take()
print("every request seen")
"""


def test_a_signal_request_made_while_its_loop_waits_is_always_seen():
    result = subprocess.run([sys.executable, "-c", SIGNALLED_WHILE_WAITING], capture_output=True, text=True,
                            timeout=30)
    assert result.stdout.strip() == "every request seen", result.stderr


WAITING_LONG = """
import os, signal, threading, time
from uwb_common.core.signals import SignalRequest
request = SignalRequest().listen()
threading.Timer(0.1, os.kill, (os.getpid(), signal.SIGTERM)).start()
start_s = time.monotonic()
print(request.wait(10.0), request.reason, time.monotonic() - start_s < 1.0)
"""


def test_a_signal_ends_a_long_wait_at_once():
    result = subprocess.run([sys.executable, "-c", WAITING_LONG], capture_output=True, text=True, timeout=30)
    assert result.stdout.split() == ["True", "SIGTERM", "True"], result.stderr


# What rclpy's handler does after it has shut the context down: it calls the handler it found
# at init (CPython's, which marks the signal for the main thread) when the program may already
# be cleaning up with stop signals ignored. Called here directly, through its C address.
HANDLER_CALLED_LATE = """
import ctypes, signal
from uwb_common.core.signals import ignore_stop_signals, stop_on_first_signal

class SigAction(ctypes.Structure):  # glibc's struct sigaction
    _fields_ = [("handler", ctypes.c_void_p), ("mask", ctypes.c_ubyte * 128), ("flags", ctypes.c_int),
                ("restorer", ctypes.c_void_p)]

stop_on_first_signal()
found_at_init = SigAction()
assert ctypes.CDLL(None).sigaction(signal.SIGTERM, None, ctypes.byref(found_at_init)) == 0
ignore_stop_signals()
ctypes.CFUNCTYPE(None, ctypes.c_int)(found_at_init.handler)(signal.SIGTERM)
sum(range(1000))  # the main thread runs the handlers of marked signals between bytecodes
print("still cleaning up")
"""


def test_a_stop_signal_marked_after_signals_were_ignored_prints_no_traceback():
    """Seen once on the CI machine, eskf_node and play, SIGTERM then SIGINT: "OSError: Signal 15
    ignored due to race condition" with a traceback, from CPython finding SIG_IGN for a signal
    marked before."""
    result = subprocess.run([sys.executable, "-c", HANDLER_CALLED_LATE], capture_output=True, text=True, timeout=30)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "still cleaning up"
    assert result.stderr == "", result.stderr
