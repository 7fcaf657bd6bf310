"""The local task runner: every task once, a dead worker process survived, progress on stderr."""

import io
import os

import pytest

from flexbase.analysis.execute import run_tasks
from flexbase.errors import FlexbaseError
from flexbase.progress import Progress


def _square(x):
    return x * x


def _die_once(marker):
    """Kill the worker process the first time (a marker file remembers), then succeed."""
    if not os.path.exists(marker):
        open(marker, "w").close()
        os._exit(1)
    return "ok"


def test_every_task_runs_once():
    got = list(run_tasks(_square, {f"t{i}": i for i in range(7)}, workers=2))
    assert sorted(key for key, _, _ in got) == [f"t{i}" for i in range(7)]
    assert all(value == int(key[1:]) ** 2 and error is None for key, value, error in got)


def test_a_dead_worker_process_is_survived(tmp_path):
    alive = tmp_path / "alive"
    alive.touch()
    tasks = {"die": str(tmp_path / "marker"), **{f"t{i}": str(alive) for i in range(4)}}
    got = list(run_tasks(_die_once, tasks, workers=2))
    assert sorted(got) == sorted((key, "ok", None) for key in tasks)


def test_workers_must_be_positive():
    with pytest.raises(FlexbaseError, match="^--workers:"):
        list(run_tasks(_square, {"a": 1}, workers=0))


def test_progress_counts_done_and_failed():
    stream = io.StringIO()
    bar = Progress("x", 4, stream)
    for failed in (False, True, False, False):
        bar.update(failed)
    last = stream.getvalue().strip().splitlines()[-1]
    assert last.startswith("x: 4/4 done, 1 failed") and "ETA 0 s" in last


WORKER = '''
import os, sys, time
from flexbase.analysis.execute import run_tasks

def sleeper(folder):
    open(os.path.join(folder, str(os.getpid())), "w").close()
    time.sleep(120)

if __name__ == "__main__":
    list(run_tasks(sleeper, {"a": sys.argv[1], "b": sys.argv[1]}, workers=2))
'''


def _gone(pid: int) -> bool:
    """No such process, or a zombie (dead, not yet reaped)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] == "Z"
    except FileNotFoundError:
        return True


def test_workers_end_when_their_parent_is_killed(tmp_path):
    """kill -9 of the process running a local pool: its workers are gone within a few seconds."""
    import subprocess
    import sys
    import time

    (tmp_path / "parent.py").write_text(WORKER)
    pids = tmp_path / "pids"
    pids.mkdir()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])}
    parent = subprocess.Popen([sys.executable, str(tmp_path / "parent.py"), str(pids)], env=env)
    deadline = time.time() + 120
    while len(list(pids.iterdir())) < 2 and time.time() < deadline:
        time.sleep(0.1)
    workers = [int(p.name) for p in pids.iterdir()]
    assert len(workers) == 2 and not any(_gone(w) for w in workers)
    parent.kill()
    parent.wait()
    deadline = time.time() + 5
    while not all(_gone(w) for w in workers) and time.time() < deadline:
        time.sleep(0.1)
    assert all(_gone(w) for w in workers), "orphaned workers: " + ", ".join(str(w) for w in workers if not _gone(w))


def test_workers_are_at_most_four_per_core():
    from flexbase.analysis.execute import check_workers, max_workers

    assert max_workers() == 4 * (os.cpu_count() or 1)
    check_workers(max_workers())
    with pytest.raises(FlexbaseError, match=f"^--workers: {max_workers() + 1} local processes; allowed: at most "
                                            f"{max_workers()} "):
        check_workers(max_workers() + 1)


def test_workers_must_be_a_whole_number():
    with pytest.raises(FlexbaseError, match="^--workers: must be a whole number >= 1, got 1.5"):
        list(run_tasks(_square, {"a": 1}, workers=1.5))


def test_a_dask_run_says_that_it_waits_for_a_worker(capsys):
    import threading

    from distributed import LocalCluster

    with LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cluster:
        later = threading.Timer(2.0, cluster.scale, args=(1,))  # a worker joins after the run started waiting
        later.start()
        got = list(run_tasks(_square, {"a": 3}, scheduler=cluster.scheduler_address))
        later.join()
    assert got == [("a", 9, None)]
    assert f"waiting for a worker to join the scheduler at {cluster.scheduler_address}" in capsys.readouterr().err
