"""What the live benchmarks (`eskf_live.py`, `record.py`) share: a core of its own for the process
they measure, its CPU and memory over the steady part of a run, and the JSON document they write."""

from __future__ import annotations

import json
import os
import pathlib
import platform
import sys
import time

from uwb_common.processes import cpu_seconds, rss_mib


def own_core(share: bool = False) -> tuple[set[int] | None, set[int] | None]:
    """(a core for the measured process, the rest for everything else) with two or more cores;
    (None, None) on one core or when asked to share."""
    cores = sorted(os.sched_getaffinity(0))
    return ({cores[-1]}, set(cores[:-1])) if len(cores) >= 2 and not share else (None, None)


def pin(pid: int, own: set[int] | None, others: set[int] | None) -> None:
    """The measured process on its core, this one on the others (nothing when `own` is None)."""
    if own:
        os.sched_setaffinity(pid, own)
        os.sched_setaffinity(0, others)


class SteadySampler:
    """CPU of a process and of its main thread, and its RSS, from the end of a warm-up to the end
    of the run: `at_second` from the publisher's once-a-second callback, then `finish`."""

    def __init__(self, pid: int, warm_up_s: float) -> None:
        self._pid, self._warm_up_s = pid, warm_up_s
        self._start = self._end = None

    def at_second(self, offset_s: float) -> None:
        if self._start is None and offset_s >= self._warm_up_s:
            self._start = self._sample()

    def finish(self) -> None:
        self._end = self._sample()

    def figures(self, main_thread: str) -> dict:
        """Shares of one core (the main thread's under `<main_thread>_cpu_share`) and RSS (MiB)."""
        (wall_0, cpu_0, thread_0, rss_0), (wall_1, cpu_1, thread_1, rss_1) = self._start, self._end
        return {"process_cpu_share": (cpu_1 - cpu_0) / (wall_1 - wall_0),
                f"{main_thread}_cpu_share": (thread_1 - thread_0) / (wall_1 - wall_0),
                "rss_mib_after_warm_up": rss_0, "rss_mib_at_end": rss_1, "measured_over_s": wall_1 - wall_0}

    def _sample(self) -> tuple[float, float, float, float]:
        pid = self._pid
        return time.monotonic(), cpu_seconds(pid), cpu_seconds(pid, pid), rss_mib(pid)


def write_document(path: pathlib.Path, head: dict, results: dict, targets: dict,
                   load_before: tuple[float, float, float]) -> tuple[dict, dict]:
    """The JSON of a benchmark (`head`, then its runs and targets with the machine: load,
    cores, Python, platform) written to `path`; returns it and, per run, whether it met all
    its targets (each run's `meets_target`)."""
    document = {**head, "runs": results, "targets": targets, "load_average_before": load_before,
                "load_average_after": os.getloadavg(), "cpu_count": os.cpu_count(),
                "python": sys.version.split()[0], "platform": platform.platform()}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(document, indent=2) + "\n")
    return document, {name: all(figures["meets_target"].values()) for name, figures in results.items()}
