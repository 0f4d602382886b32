"""Searches run side by side on the machine's cores, or one after another in this process.

Each search is independent (its own start, seed and deadline), so its outcome is the same
wherever and whenever it runs: a count's best layout does not depend on the number of
workers or on which one finished first. The pool is `concurrent.futures` processes started
with `spawn` (safe from a process with threads, as a ROS node is); the PlacementModel's
tables are written once to a temporary directory (in /dev/shm where it has room) and every
worker maps them read-only, so starting one costs no copy of them.

Stopping: the caller's `checkpoint()` is called while waiting (it may raise); then a shared
event makes every running search raise at its next scoring chunk (well under a second), a
worker that has not ended within `_STOP_GRACE_S` (one still starting) is killed, and the pool
is shut down. Workers ignore SIGINT and SIGTERM: a terminal's Ctrl-C or systemd's
stop reaches the whole process group, and it is this process that decides what stops. A
worker whose caller is gone (killed outright) exits within `_ORPHAN_CHECK_S`.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import multiprocessing
import os
import shutil
import signal
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from uwb_common.core.signals import STOP_SIGNALS
from uwb_placement.core.placement_model import Checkpoint, PlacementModel
from uwb_placement.core.search import SearchOutcome, SearchSettings, search

# How often the caller's checkpoint runs while searches are under way (s).
_WAIT_S = 0.05
# How often a worker looks whether its caller is still there (s).
_ORPHAN_CHECK_S = 0.5
# How long a stopped worker may take to end its search before it is killed (s).
_STOP_GRACE_S = 0.3


@dataclass(frozen=True)
class SearchJob:
    start: np.ndarray  # candidate rows
    pairs: np.ndarray
    seed: tuple[int, ...]  # the search's own generator: np.random.default_rng(seed)
    deadline_s: float  # time.monotonic()


class SearchStoppedError(Exception):
    """A worker's search was told to stop."""


def _table_directory(model: PlacementModel) -> str | None:
    """/dev/shm when it holds the tables twice over (memory, no disk writes), else the default."""
    needed = 2 * sum(array.nbytes for array in (model.unit_components, *model.tag_links.arrays(),
                                               *model.anchor_links.arrays()))
    try:
        return "/dev/shm" if shutil.disk_usage("/dev/shm").free > needed else None
    except OSError:  # no /dev/shm (not Linux)
        return None


def available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class SearchPool:
    """Runs SearchJobs on `workers` processes (inline for one); use as a context manager."""

    def __init__(self, model: PlacementModel, settings: SearchSettings, workers: int,
                 checkpoint: Checkpoint | None = None) -> None:
        self._model, self._settings, self._checkpoint = model, settings, checkpoint or (lambda: None)
        self.workers = workers
        self._executor: concurrent.futures.ProcessPoolExecutor | None = None
        if workers > 1:
            self._tables = tempfile.mkdtemp(prefix="uwb-placement-", dir=_table_directory(model))
            model.share_tables(self._tables)
            context = multiprocessing.get_context("spawn")
            self._stop = context.Event()
            self._executor = concurrent.futures.ProcessPoolExecutor(
                workers, mp_context=context, initializer=_start_worker, initargs=(model, settings, self._stop))

    def __enter__(self) -> SearchPool:
        return self

    def __exit__(self, *_exc) -> None:
        self.close()

    def close(self) -> None:
        if self._executor is None:
            return
        self._stop.set()
        # The executor's own handles on its processes (no public one): a worker still starting
        # up (a second or more on a loaded machine) would only see the stop at its first search.
        workers = list(self._executor._processes.values())
        self._executor.shutdown(wait=False, cancel_futures=True)
        deadline_s = time.monotonic() + _STOP_GRACE_S
        for worker in workers:
            worker.join(max(deadline_s - time.monotonic(), 0.0))
            if worker.is_alive():
                worker.kill()  # it holds nothing but a read-only map of the tables
                worker.join()
        self._executor = None
        shutil.rmtree(self._tables, ignore_errors=True)
        self._model.table_directory = None  # it pickles whole again

    def run(self, jobs: list[SearchJob], on_done: Callable[[int, SearchOutcome], None]) -> list[SearchOutcome]:
        """Every job's outcome, in the jobs' order; `on_done(index, outcome)` as each ends."""
        if self._executor is None:
            return [self._run_here(index, job, on_done) for index, job in enumerate(jobs)]
        self._checkpoint()  # a caller shutting down is told so before anything is submitted
        try:
            with _stop_signals_held():  # submitting starts the workers
                futures = {self._executor.submit(_search_in_worker, job): index for index, job in enumerate(jobs)}
        except RuntimeError:  # the interpreter began to exit (concurrent.futures refuses new work)
            self._checkpoint()  # the caller's own reason, when it has one
            raise
        outcomes: list[SearchOutcome | None] = [None] * len(jobs)
        pending = set(futures)
        try:
            while pending:
                self._checkpoint()
                done, pending = concurrent.futures.wait(pending, _WAIT_S, concurrent.futures.FIRST_COMPLETED)
                for future in sorted(done, key=futures.get):
                    outcomes[futures[future]] = outcome = future.result()
                    on_done(futures[future], outcome)
        except BaseException:
            self.close()  # stop what runs, then let the caller's exception through
            raise
        return outcomes

    def _run_here(self, index: int, job: SearchJob, on_done) -> SearchOutcome:
        self._checkpoint()  # the model calls it too, between scoring chunks
        outcome = search(self._model, job.start, job.pairs, self._settings, np.random.default_rng(job.seed),
                         job.deadline_s)
        on_done(index, outcome)
        return outcome


_worker: dict = {}
# glibc serves allocations above its mmap threshold (128 kB at start) with fresh pages, and
# raises the threshold to the size of an mmapped block once one is freed. A new process that
# only unpickled its tables never freed one, so every scoring temporary (N × options × 8 bytes)
# would fault in new pages: searches ran 2–3× slower than in the caller. Freeing one block of
# this size at the start lets them reuse the heap.
_HEAP_WARM_UP_BYTES = 16 << 20  # below glibc's 32 MB ceiling for the threshold


@contextlib.contextmanager
def _stop_signals_held():
    """SIGINT and SIGTERM held (blocked) in this thread while it starts workers: a new process
    inherits the mask, so a Ctrl-C to the process group that comes while a worker starts up
    waits in it until `_start_worker` ignores it, instead of killing it before it has read its
    start-up data (the caller's write of that data would then never end)."""
    if not hasattr(signal, "pthread_sigmask"):  # not POSIX
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _start_worker(model: PlacementModel, settings: SearchSettings, stop) -> None:
    for signal_number in STOP_SIGNALS:
        signal.signal(signal_number, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)  # what came while starting is dropped
    np.empty(_HEAP_WARM_UP_BYTES, np.uint8)  # allocated and freed at once (see _HEAP_WARM_UP_BYTES)
    threading.Thread(target=_exit_when_orphaned, args=(os.getppid(),), daemon=True).start()

    def checkpoint() -> None:
        if stop.is_set():
            raise SearchStoppedError

    model.checkpoint = checkpoint
    _worker.update(model=model, settings=settings)


def _exit_when_orphaned(caller_pid: int) -> None:
    """The pool's queues never close while sibling workers hold them: without its caller, a
    worker would wait for work forever."""
    while os.getppid() == caller_pid:
        time.sleep(_ORPHAN_CHECK_S)
    os._exit(0)


def _search_in_worker(job: SearchJob) -> SearchOutcome:
    return search(_worker["model"], job.start, job.pairs, _worker["settings"], np.random.default_rng(job.seed),
                  job.deadline_s)
