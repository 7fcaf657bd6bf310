"""Run many independent tasks on local processes or a Dask cluster, yielding each result as it finishes.

Locally the tasks go to a :class:`concurrent.futures.ProcessPoolExecutor`
(all cores by default, processes reused for many tasks); with a scheduler
address they go to a ``dask.distributed`` cluster.  A task function should
catch its own errors and return a record; what this module reports as an
error is what the machinery lost: a worker process that died (the local pool
is restarted and the unfinished tasks are resubmitted, up to
:data:`ATTEMPTS` times; Dask reschedules by itself and reports
``KilledWorker`` when it gives up).  Local workers end when their parent
process dies, also by ``kill -9`` (:func:`_end_with_parent`), and import
the modules that registered controllers in the parent
(:func:`flexbase.controllers.register_controller`), so they know them too.

:func:`run_stored` runs cases whose records go to a
:class:`flexbase.results.store.RecordStore`, each case once across every
process filling that store (the sweep's and the benchmark's cases).
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
import uuid
from collections.abc import Mapping
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from ..controllers import registered_modules
from ..errors import FlexbaseError
from ..results.store import RecordStore

#: Local pools a task is started in before it is reported lost (a dead worker process breaks its pool).
ATTEMPTS = 3
#: Tasks in flight per worker process or Dask thread: one running, one waiting (no worker waits for this process).
IN_FLIGHT_PER_WORKER = 2
#: Most local worker processes per core (each is a Python process with numba and the compiled code loaded).
MAX_WORKERS_PER_CORE = 4
#: Most tasks in flight at once, whatever the workers (a caller may hold an open file per task, see run_tasks).
MAX_IN_FLIGHT = 256
#: prctl option: the signal a process gets when its parent dies (linux/prctl.h).
PR_SET_PDEATHSIG = 1
#: Polling period of the parent watchdog where prctl is not available [s].
WATCH_S = 1.0


def run_tasks(fn, tasks, workers: int | None = None, scheduler: str | None = None):
    """Run ``fn(task)`` for every task; yield ``(key, value, error)`` as each finishes.

    Tasks are drawn from ``tasks`` one at a time, as workers free up: at
    most :func:`in_flight` of them are submitted and not yet yielded, and
    the next one is drawn only after a finished one was yielded.  A caller
    may therefore hold something per task drawn (a sweep holds its case's
    lock, :func:`run_stored`) and know that it holds
    at most that many at once.

    Parameters
    ----------
    fn : callable
        A module-level (picklable) function of one task.
    tasks : dict or iterable of (key, task)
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
    pairs = iter(tasks.items() if isinstance(tasks, Mapping) else tasks)
    if scheduler:
        yield from _dask(fn, pairs, scheduler)
    else:
        yield from _local(fn, pairs, workers or os.cpu_count() or 1)


def in_flight(workers: int) -> int:
    """Most tasks submitted and not yet yielded for ``workers`` worker processes (or Dask threads):
    :data:`IN_FLIGHT_PER_WORKER` each, at most :data:`MAX_IN_FLIGHT`."""
    return min(IN_FLIGHT_PER_WORKER * max(workers, 1), MAX_IN_FLIGHT)


def max_workers() -> int:
    """Most local worker processes: :data:`MAX_WORKERS_PER_CORE` per core of this machine."""
    return MAX_WORKERS_PER_CORE * (os.cpu_count() or 1)


def check_workers(workers) -> None:
    """Raise a one-line error unless ``workers`` is None or a whole number from 1 to :func:`max_workers` (checked
    before anything is created)."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise FlexbaseError(f"--workers: must be a whole number >= 1, got {workers!r}")
    if workers is not None and workers > max_workers():
        raise FlexbaseError(f"--workers: {workers} local processes; allowed: at most {max_workers()} "
                            f"({MAX_WORKERS_PER_CORE} per core of this machine: more only add memory), or --scheduler "
                            "for a cluster")


def _start_worker(parent: int, modules: tuple) -> None:
    """Worker initializer: :func:`_end_with_parent`, then the parent's controller-registering ``modules`` imported."""
    from ..controllers import import_registered

    _end_with_parent(parent)
    import_registered(modules)


def _end_with_parent(parent: int) -> None:
    """The worker ends when its parent process dies (so a killed sweep leaves no orphans).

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


def _local(fn, pairs, workers):
    """The local pool.  A dead worker process breaks the pool: its unfinished tasks go to a fresh pool, each task
    up to :data:`ATTEMPTS` times."""
    retry, attempts, running = [], {}, {}  # running: future -> (key, task)
    pool, finished = None, False
    try:
        while True:
            while len(running) < in_flight(workers):
                pair = retry.pop() if retry else next(pairs, None)
                if pair is None:
                    break
                if pool is None:
                    pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                                               initializer=_start_worker,
                                               initargs=(os.getpid(), registered_modules()))
                running[pool.submit(fn, pair[1])] = pair
            if not running:
                finished = True
                return
            done, broken = wait(running, return_when=FIRST_COMPLETED).done, False
            while done:
                future = done.pop()
                key, task = running.pop(future)
                try:
                    value = future.result()
                except BrokenProcessPool:
                    attempts[key] = attempts.get(key, 0) + 1
                    if attempts[key] < ATTEMPTS:
                        retry.append((key, task))
                    else:
                        yield key, None, f"worker process died {ATTEMPTS} times while running it"
                    if not broken:  # the pool's other tasks: finished before the death, or broken too
                        broken = True
                        done |= wait(running).done
                    continue
                except Exception as exc:  # e.g. the task could not be pickled
                    yield key, None, f"{type(exc).__name__}: {exc}"
                    continue
                yield key, value, None
            if broken:
                pool.shutdown(wait=True)
                pool = None
    finally:
        if pool is not None:
            if not finished:  # Ctrl-C or an error here: stop the tasks already running too
                for process in list(
                    (getattr(pool, "_processes", None) or {}).values()
                ):  # no public API before Python 3.14
                    process.terminate()
            pool.shutdown(wait=finished, cancel_futures=True)


def _dask(fn, pairs, scheduler):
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
        # Keys of this run only: the scheduler shares a task between the clients that submit one key, and
        # releasing it from one of them could cancel it for another (a second sweep into the same folder).
        run = uuid.uuid4().hex[:8]
        futures, finished = {}, as_completed()

        def submit():
            while len(futures) < in_flight(sum(client.nthreads().values())):
                pair = next(pairs, None)
                if pair is None:
                    return
                future = client.submit(fn, pair[1], key=f"flexbase-{pair[0]}-{run}")
                futures[future] = pair[0]
                finished.add(future)

        submit()
        for future in finished:
            key = futures.pop(future)
            try:
                value = future.result()
            except Exception as exc:  # KilledWorker after the scheduler's retries, or a lost connection
                value, error = None, f"{type(exc).__name__}: {exc}".splitlines()[0]
            else:
                error = None
            future.release()
            yield key, value, error
            submit()
    finally:
        client.close()


def run_stored(fn, store: RecordStore, todo: dict, records: dict, workers: int | None = None,
               scheduler: str | None = None, on_record=None) -> int:
    """Run each case of ``todo`` once across every process filling ``store``, storing each record as it finishes.

    The process holds a case's lock (:meth:`RecordStore.lock
    <flexbase.results.store.RecordStore.lock>`) from before the case is
    submitted (to a local worker or a Dask cluster alike, :func:`run_tasks`)
    until its record is stored, and takes a lock only without waiting: at most
    :func:`in_flight` cases are held at once.  So two processes filling one
    store share the work: each skips the cases the other holds, and once its
    own are stored (holding no lock) waits for each skipped case's lock in turn
    and takes the stored record, or runs the case itself if none was stored
    (the other process died).  A case the machinery lost (a dead worker) is
    stored as an error, and so is a result from a worker that ran other code
    (another :attr:`~flexbase.results.store.RecordStore.source`).

    Parameters
    ----------
    fn : callable
        ``fn(case) -> record`` (module-level, picklable), a record of
        ``store``'s kind (``case_id``, ``summary``, ``error``, ``source``).
    store : RecordStore
    todo : dict
        case_id -> case: the cases to run (not changed).
    records : dict
        case_id -> record read from ``store`` before; every record stored or taken is put in it.
    workers, scheduler
        As for :func:`run_tasks`.
    on_record : callable, optional
        Called with each record as it is stored or taken (a progress line).

    Returns
    -------
    int
        How many cases of ``todo`` another process ran (their records taken from the store).
    """
    by_another = 0
    while todo:
        locks, held = {}, {}
        try:
            for case_id, record, lost in run_tasks(fn, _claimed(store, todo, records, locks, held), workers,
                                                   scheduler):
                if lost is not None:
                    record = {"case_id": case_id, "summary": None, "error": lost, "source": store.source}
                elif record["source"] != store.source:
                    record = {"case_id": case_id, "summary": None, "source": store.source,
                              "error": f"the worker ran flexbase source {record['source']}, this machine has "
                                       f"{store.source}"}
                store.write(record)
                os.close(locks.pop(case_id))
                records[case_id] = record
                if on_record:
                    on_record(record)
        finally:
            for fd in locks.values():
                os.close(fd)
        todo = {}
        for case_id, case in held.items():  # this process holds no lock now: wait for each other one's, one at a time
            fd = store.lock(case_id, wait=True)
            try:
                record = store.fresh(case_id, records.get(case_id))
            finally:
                os.close(fd)
            if record is None:  # that process failed or died before storing it: run it here
                todo[case_id] = case
                continue
            records[case_id] = record
            by_another += 1
            if on_record:
                on_record(record)
    return by_another


def _claimed(store: RecordStore, todo: dict, records: dict, locks: dict, held: dict):
    """Yield ``(case_id, case)`` for each case of ``todo`` this process takes, holding its lock.

    Each case's lock is tried without waiting when the case is drawn
    (:func:`run_tasks` draws the next case as a worker frees up).  A case whose
    lock this process gets and that no other process stored meanwhile
    (:meth:`RecordStore.fresh <flexbase.results.store.RecordStore.fresh>`;
    ``records``: the records read before) is yielded, its open lock file put
    in ``locks`` (case_id -> file descriptor) for the caller to close once the
    case's record is stored.  Every other case (another process holds or
    stored it) goes to ``held`` (case_id -> case), its lock released at once.
    """
    for case_id, case in todo.items():
        fd = store.lock(case_id, wait=False)
        if fd is not None and store.fresh(case_id, records.get(case_id)) is None:
            locks[case_id] = fd
            yield case_id, case
            continue
        if fd is not None:
            os.close(fd)
        held[case_id] = case
