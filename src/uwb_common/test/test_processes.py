"""uwb_common.processes helpers that a test can prove without a ROS graph."""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys
import textwrap

from uwb_common.processes import BusyProcesses

REPORT_NICENESS = textwrap.dedent("""
    import os, pathlib, sys, threading
    from uwb_common.processes import set_own_niceness
    started = threading.Event()
    threading.Thread(target=lambda: (started.set(), threading.Event().wait(5)), daemon=True).start()
    started.wait()
    set_own_niceness(int(sys.argv[1]))
    tasks = [int(task.name) for task in pathlib.Path("/proc/self/task").iterdir()]
    print(sorted({os.getpriority(os.PRIO_PROCESS, task) for task in tasks}), len(tasks))
    # Empty for a process in the kernel's default group (a container's init session, no setsid since).
    autogroup = pathlib.Path("/proc/self/autogroup")
    fields = autogroup.read_text().split() if autogroup.exists() else []
    print(fields[-1] if fields else "none")
""")


def nicer_than_now(step: int) -> int:
    """A niceness `step` above this process's (raising one's own nice needs no privilege: a CI
    may run the tests niced already, without CAP_SYS_NICE)."""
    return min(os.getpriority(os.PRIO_PROCESS, 0) + step, 19)


def report_niceness(niceness: int, **popen_arguments) -> list[str]:
    result = subprocess.run([sys.executable, "-c", REPORT_NICENESS, str(niceness)], capture_output=True, text=True,
                            timeout=30, **popen_arguments)
    assert result.returncode == 0, result.stderr
    return result.stdout.splitlines()


def test_set_own_niceness_lowers_every_thread_and_the_session_it_leads():
    """In a session of its own, as NodeProcess starts them."""
    niceness = nicer_than_now(7)
    threads, autogroup = report_niceness(niceness, start_new_session=True)
    assert threads == f"[{niceness}] 2"  # the main thread and the one started before
    if pathlib.Path("/proc/self/autogroup").exists():  # a new session is a group of its own
        assert autogroup == str(niceness)


def test_set_own_niceness_leaves_a_shared_session_alone():
    """Started from a terminal (`ros2 run`), the terminal's other programs keep their share."""
    before = pathlib.Path("/proc/self/autogroup").read_text() if pathlib.Path("/proc/self/autogroup").exists() else ""
    niceness = nicer_than_now(3)
    threads, _ = report_niceness(niceness)
    assert threads == f"[{niceness}] 2"
    if before:
        assert pathlib.Path("/proc/self/autogroup").read_text() == before


def test_busy_processes_each_lead_a_session_of_their_own():
    """So that they load the nodes, each in its own session too, rather than this process."""
    with BusyProcesses(2) as busy:
        assert [os.getsid(pid) for pid in busy.pids] == busy.pids
