"""The local task runner: every task once, a dead worker process survived, progress on stderr."""

import io
import os

import pytest

from flexbase.analysis.execute import Progress, run_tasks
from flexbase.errors import FlexbaseError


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
