"""Run many independent tasks on local processes or a Dask cluster, yielding each result as it finishes.

Locally the tasks go to a :class:`concurrent.futures.ProcessPoolExecutor`
(all cores by default, processes reused for many tasks); with a scheduler
address they go to a ``dask.distributed`` cluster.  A task function should
catch its own errors and return a record; what this module reports as an
error is what the machinery lost: a worker process that died (the local pool
is restarted and the unfinished tasks are resubmitted, up to
:data:`ATTEMPTS` times; Dask reschedules by itself and reports
``KilledWorker`` when it gives up).  Local workers end when their parent
process dies, also by ``kill -9`` (:func:`_end_with_parent`).
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures import as_completed as local_completed
from concurrent.futures.process import BrokenProcessPool

from ..errors import FlexbaseError

#: Local pools started for one batch of tasks before unfinished tasks are reported lost.
ATTEMPTS = 3
#: prctl option: the signal a process gets when its parent dies (linux/prctl.h).
PR_SET_PDEATHSIG = 1
#: Polling period of the parent watchdog where prctl is not available [s].
WATCH_S = 1.0


def run_tasks(fn, tasks: dict, workers: int | None = None, scheduler: str | None = None):
    """Run ``fn(task)`` for every task; yield ``(key, value, error)`` as each finishes.

    Parameters
    ----------
    fn : callable
        A module-level (picklable) function of one task.
    tasks : dict
        Key (str, unique) -> task (picklable).
    workers : int, optional
        Local worker processes (default: all cores); ignored with ``scheduler``.
    scheduler : str, optional
        Address of a ``dask.distributed`` scheduler, e.g. ``tcp://host:8786``.

    Yields
    ------
    key, value, error
        ``error`` is None or a one-line message (the task was lost, ``value`` is None).
    """
    check_workers(workers)
    if scheduler:
        yield from _dask(fn, tasks, scheduler)
    else:
        yield from _local(fn, tasks, workers or os.cpu_count() or 1)


def check_workers(workers) -> None:
    """Raise a one-line error unless ``workers`` is None or a whole number >= 1 (checked before anything is created)."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise FlexbaseError(f"--workers: must be a whole number >= 1, got {workers!r}")


def _end_with_parent(parent: int) -> None:
    """Worker initializer: the worker ends when its parent process dies (so a killed sweep leaves no orphans).

    On Linux the kernel sends SIGKILL at the parent's death (``prctl(PR_SET_PDEATHSIG)``);
    elsewhere a daemon thread polls :func:`os.getppid` every :data:`WATCH_S`.
    """
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    else:
        threading.Thread(target=_watch, args=(parent,), daemon=True).start()
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)


def _watch(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(WATCH_S)
    os._exit(1)


def _local(fn, tasks, workers):
    pending = dict(tasks)
    for _ in range(ATTEMPTS):
        if not pending:
            return
        pool = ProcessPoolExecutor(min(workers, len(pending)), mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_end_with_parent, initargs=(os.getpid(),))
        finished = False
        try:
            futures = {pool.submit(fn, task): key for key, task in pending.items()}
            for future in local_completed(futures):
                key = futures[future]
                try:
                    value = future.result()
                except BrokenProcessPool:
                    continue  # a worker died: resubmitted to a fresh pool below
                except Exception as exc:  # e.g. the task could not be pickled
                    del pending[key]
                    yield key, None, f"{type(exc).__name__}: {exc}"
                    continue
                del pending[key]
                yield key, value, None
            finished = True
        finally:
            if not finished:  # Ctrl-C or an error here: stop the tasks already running too (they may store results)
                for process in list(
                    (getattr(pool, "_processes", None) or {}).values()
                ):  # no public API before Python 3.14
                    process.terminate()
            pool.shutdown(wait=finished, cancel_futures=True)
    for key in pending:
        yield key, None, f"worker process died {ATTEMPTS} times while running it"


def _dask(fn, tasks, scheduler):
    try:
        from distributed import Client, as_completed
    except ImportError:  # pragma: no cover - a pinned dependency
        raise FlexbaseError("--scheduler: needs the distributed package (pip install distributed)") from None
    try:
        client = Client(scheduler, timeout="20s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise FlexbaseError(f"--scheduler: cannot connect to {scheduler!r}: {exc}") from None
    try:
        if not client.scheduler_info().get("workers"):
            print(
                f"flexbase: waiting for a worker to join the scheduler at {scheduler} ...", file=sys.stderr, flush=True
            )
            client.wait_for_workers(1)
        futures = {client.submit(fn, task, key=f"flexbase-{key}", pure=False): key for key, task in tasks.items()}
        for future in as_completed(futures):
            key = futures[future]
            try:
                value = future.result()
            except Exception as exc:  # KilledWorker after the scheduler's retries, or a lost connection
                yield key, None, f"{type(exc).__name__}: {exc}".splitlines()[0]
                continue
            future.release()
            yield key, value, None
    finally:
        client.close()


class Progress:
    """A progress line on stderr: tasks done of total, failures, and the estimated time left.

    On a terminal it is rewritten in place; elsewhere a line is written at
    every tenth of the work and at the end, so logs stay short.
    """

    def __init__(self, label: str, total: int, stream=None):
        self.label, self.total, self.done, self.failed = label, total, 0, 0
        self.stream = stream or sys.stderr
        self.live = self.stream.isatty()
        self.start = time.perf_counter()
        self._tenth = 0

    def update(self, failed: bool) -> None:
        """Count one finished task (``failed``: it did not succeed)."""
        self.done += 1
        self.failed += int(failed)
        tenth = 10 * self.done // max(self.total, 1)
        final = self.done >= self.total
        if not (self.live or final or tenth > self._tenth):
            return
        self._tenth = tenth
        elapsed = time.perf_counter() - self.start
        eta = elapsed / self.done * (self.total - self.done)
        line = (f"{self.label}: {self.done}/{self.total} done, {self.failed} failed, "
                f"{elapsed:.0f} s elapsed, ETA {eta:.0f} s")
        self.stream.write(("\r" + line if self.live else line) + ("\n" if final or not self.live else ""))
        self.stream.flush()
