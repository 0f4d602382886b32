"""Start installed ROS executables as child processes (with params files), stop them as a
terminal would: the test harness, the benchmarks and the evaluation share this."""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from typing import Any

import psutil
import yaml
from ament_index_python.packages import get_package_prefix

from uwb_common.core.ros_environment import require_loopback


def executable_path(package: str, executable: str) -> pathlib.Path:
    """Where colcon installed `executable` of `package` (where `ros2 run` looks)."""
    path = pathlib.Path(get_package_prefix(package)) / "lib" / package / executable
    if not path.is_file():
        raise FileNotFoundError(f"{package} has no installed executable '{executable}' at {path}")
    return path


class _NoAliasDumper(yaml.SafeDumper):
    """rcl's params-file parser refuses YAML aliases, which PyYAML writes for a repeated object."""

    def ignore_aliases(self, data) -> bool:
        return True


def write_params_file(path: pathlib.Path, parameters: Mapping[str, Any], node_name: str = "/**") -> pathlib.Path:
    """Write `parameters` as a ROS params file applying to `node_name` (default: every node)."""
    path.write_text(yaml.dump({node_name: {"ros__parameters": dict(parameters)}}, Dumper=_NoAliasDumper,
                              sort_keys=False))
    return path


class NodeProcess:
    """One node executable running in its own process, its output kept in a log file."""

    def __init__(
        self,
        package: str,
        executable: str,
        log_path: pathlib.Path,
        params_files: Sequence[pathlib.Path] = (),
        ros_arguments: Sequence[str] = (),
        arguments: Sequence[str] = (),
        *,
        installed_at: pathlib.Path | None = None,
        environment: Mapping[str, str] | None = None,
    ) -> None:
        """`installed_at`: the executable's path, when it is not where this environment's ament
        index puts it (another workspace's, run in its `environment`; default: this process's)."""
        require_loopback()
        command = [str(installed_at or executable_path(package, executable)), *arguments, "--ros-args"]
        for params_file in params_files:
            command += ["--params-file", str(params_file)]
        command += list(ros_arguments)
        self.command = command
        self.log_path = log_path
        self._log = open(log_path, "wb")  # noqa: SIM115 - the child writes to it until stop()
        # A session of its own so that stop() reaches the re-executed interpreter too.
        self._process = subprocess.Popen(
            command, stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            start_new_session=True, env=dict(os.environ if environment is None else environment, PYTHONUNBUFFERED="1"),
        )

    @property
    def pid(self) -> int:
        return self._process.pid

    @property
    def returncode(self) -> int | None:
        return self._process.poll()

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def last_output_line(self) -> str:
        """The last line the node wrote (its one-line error, when it failed)."""
        lines = self.output().strip().splitlines()
        return lines[-1] if lines else "(no output)"

    def wait(self, timeout_s: float) -> int:
        return self._process.wait(timeout=timeout_s)

    def wait_for_output(self, text: str, timeout_s: float = 10.0) -> None:
        """Block until `text` appears in the node's output; AssertionError with the log if not."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if text in self.output():
                return
            if self.returncode is not None:
                break
            time.sleep(0.05)
        raise AssertionError(f"'{text}' not seen from {self.command[0]}; its output:\n{self.output()}")

    def send_signal(self, signal_number: int) -> None:
        """Signal the node's whole process group, as a terminal's Ctrl-C or a supervisor would."""
        os.killpg(self._process.pid, signal_number)

    def stop(self, timeout_s: float = 10.0) -> int:
        """Ctrl-C the node (as a terminal would), kill it if it does not exit in time."""
        if self._process.poll() is None:
            self.send_signal(signal.SIGINT)
            try:
                self._process.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                os.killpg(self._process.pid, signal.SIGKILL)
                self._process.wait()
        self._log.close()
        return self._process.returncode


class ProcessLauncher:
    """Starts installed executables as NodeProcesses, each with its log and params file in
    `work_dir` (`<executable>_<n>.log`, `.params.yaml`); the pytest fixture `launch_node` is
    one, and a script's job another."""

    def __init__(self, work_dir: pathlib.Path) -> None:
        self._work_dir = work_dir
        self.processes: list[NodeProcess] = []

    def __call__(self, package: str, executable: str, parameters: Mapping[str, Any] | None = None,
                 params_files: Sequence[pathlib.Path] = (), ros_arguments: Sequence[str] = (),
                 arguments: Sequence[str] = ()) -> NodeProcess:
        files = [pathlib.Path(path) for path in params_files]
        name = f"{executable}_{len(self.processes)}"
        if parameters:
            files.append(write_params_file(self._work_dir / f"{name}.params.yaml", parameters))
        process = NodeProcess(package, executable, self._work_dir / f"{name}.log", params_files=files,
                              ros_arguments=ros_arguments, arguments=arguments)
        self.processes.append(process)
        return process

    def stop_all(self) -> None:
        """The last started first: a recorder or a node before what feeds it."""
        for process in reversed(self.processes):
            process.stop()


def cpu_seconds(pid: int, thread_id: int | None = None) -> float:
    """User + system CPU (s) that process `pid`, or its thread `thread_id`, has used so far."""
    process = psutil.Process(pid)
    if thread_id is None:
        times = process.cpu_times()
        return times.user + times.system
    thread = next(thread for thread in process.threads() if thread.id == thread_id)
    return thread.user_time + thread.system_time


def rss_mib(pid: int) -> float:
    """The resident memory of process `pid` (MiB)."""
    return psutil.Process(pid).memory_info().rss / 2 ** 20


def cpu_seconds_by_process_group() -> dict[int, float]:
    """User + system CPU (s) of every live process, summed per process group (a NodeProcess's
    pid: its session's leader and whatever it re-executed); one pass over the processes."""
    totals: dict[int, float] = {}
    for process in psutil.process_iter(["cpu_times"]):
        times = process.info["cpu_times"]
        try:
            group = os.getpgid(process.pid)
        except ProcessLookupError:  # gone meanwhile
            continue
        if times is not None:
            totals[group] = totals.get(group, 0.0) + times.user + times.system
    return totals


def set_own_niceness(niceness: int) -> None:
    """Run this process, every thread of it, at `niceness` (below 0 needs CAP_SYS_NICE: OSError
    otherwise). Where the kernel groups each session's processes (autogroup) it first shares
    the CPU between the groups by the group's nice: that is set too when this process leads
    its session (every NodeProcess does), never for a session it shares (a user's terminal)."""
    for task in pathlib.Path("/proc/self/task").iterdir():
        os.setpriority(os.PRIO_PROCESS, int(task.name), niceness)
    autogroup = pathlib.Path("/proc/self/autogroup")
    if os.getsid(0) == os.getpid() and autogroup.exists():
        autogroup.write_text(f"{niceness}\n")


class BusyProcesses:
    """`count` processes that each keep a core busy (a pure-Python loop) until closed: the other
    work a handheld's computer does, for load tests and benchmarks. A context manager.

    Each in a session of its own, as every NodeProcess is (and a service under systemd, in a
    cgroup of its own): where the kernel shares the CPU between sessions first (autogroup),
    three busy processes in the caller's session would share one session's part, and starve
    the caller (a test's probe, a player) instead of loading the nodes (measured: 0.35 core
    each beside 0.96 for one in its own session)."""

    def __init__(self, count: int) -> None:
        self._processes = [subprocess.Popen([sys.executable, "-c", "while True: pass"],
                                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                            start_new_session=True)
                           for _ in range(count)]

    @property
    def pids(self) -> list[int]:
        return [process.pid for process in self._processes]

    def close(self) -> None:
        for process in self._processes:
            process.kill()
        for process in self._processes:
            process.wait()

    def __enter__(self) -> BusyProcesses:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()
