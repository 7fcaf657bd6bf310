"""Workspace sweeps: validation before anything runs, outside points, no lost or duplicated work
(interrupted and resumed, a killed Dask worker), and the same table locally and on a Dask LocalCluster.

The orchestration tests run the cases with :func:`sweep_cases.fake_case` (a record made from the case's id, no
simulation): what they check is which cases run, where, how often and what is stored, not the physics.  The sweep
of real closed-loop runs is the module fixture ``real`` (one worker process)."""

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import sweep_cases
from sweep_cases import fake_case

from flexbase._jit import source_hash
from flexbase.analysis.sweep import builtin_sweeps, load_sweep, plan, reachable, run_case, run_sweep, sweep_from_dict
from flexbase.cli import main
from flexbase.errors import FlexbaseError
from flexbase.results.io import is_summary

#: A tiny sweep: 3 x 2 start points near the paper's, a 0.3 m path in -x, T = 1 s, settle 0.5 s.
TINY = """# tiny test sweep
robot = "paper-3r"
controllers = ["pinv-vs", "pinv"]
settle = 0.5
[start]
x = [0.55, 0.75, 3]
y = [0.25, 0.35, 2]
[path]
directions = [[-1.0, 0.0]]
lengths = [0.3]
durations = [1.0]
[success]
max_tip_error_m = 1.0e-3
residual_base_deflection_m = 1.0e-3
"""


def _write(tmp_path, text, name="tiny.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _comparable(frame: pd.DataFrame) -> pd.DataFrame:
    """The table without the columns that measure the machine (wall_time_s, compile_time_s)."""
    return frame.drop(columns=["wall_time_s", "compile_time_s"]).reset_index(drop=True)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The tiny sweep run once, uninterrupted, on the local executor, its cases made by ``fake_case``."""
    root = tmp_path_factory.mktemp("reference")
    spec = _write(root, TINY)
    summary = run_sweep(load_sweep(spec), root / "out", workers=2, progress=False, run=fake_case)
    return spec, summary, pd.read_parquet(root / "out" / "table.parquet")


#: A coarse grid over the start points of the paper's 1 m path (T = 9 s, short settle), real closed-loop runs.
COARSE = {"robot": "paper-3r", "controllers": ["pinv-vs", "extended-jacobian"], "settle": 0.5,
          "start": {"x": [0.15, 0.85, 6], "y": [-0.4, 0.4, 6]},
          "path": {"directions": [[-1.0, 0.0]], "lengths": [1.0], "durations": [9.0]},
          "success": {"max_tip_error_m": 1.0e-3, "peak_base_deflection_m": 0.02}}


@pytest.fixture(scope="module")
def real(tmp_path_factory):
    """The coarse sweep of real closed-loop runs (:func:`run_case`), on one worker process."""
    out = tmp_path_factory.mktemp("real")
    summary = run_sweep(sweep_from_dict(COARSE, "coarse"), out, workers=1, progress=False)
    return out, summary, pd.read_parquet(out / "table.parquet")


@pytest.mark.parametrize("edit, field", [
    (('robot = "paper-3r"', 'colour = 1\nrobot = "paper-3r"'), "colour"),
    (("[start]\n", "[start]\nspacing = 2\n"), "start.spacing"),
    (("x = [0.55, 0.75, 3]", "x = [0.55, 0.75, 0]"), "start.x"),
    (("x = [0.55, 0.75, 3]", "x = [0.75, 0.55, 3]"), "start.x"),
    (("durations = [1.0]", "durations = []"), "path.durations"),
    (("durations = [1.0]", "durations = [1.0, 0.0]"), "path.durations"),
    (("lengths = [0.3]", "lengths = [-0.3]"), "path.lengths"),
    (('controllers = ["pinv-vs", "pinv"]', 'controllers = ["pinv-vs", "magic"]'), "controllers"),
    (("x = [0.55, 0.75, 3]\ny = [0.25, 0.35, 2]", "points = [[0.7, 0.3], [0.95, 0.0]]"), "start.points[1]"),
    (("x = [0.55, 0.75, 3]\ny = [0.25, 0.35, 2]", "points = []"), "start.points"),
    (("x = [0.55, 0.75, 3]\ny = [0.25, 0.35, 2]", "x = [1.0, 1.5, 3]\ny = [1.0, 1.5, 3]"), "start"),
    (("settle = 0.5", "settle = -1.0"), "settle"),
    (("max_tip_error_m = 1.0e-3", "max_tip_error = 1.0e-3"), "success.max_tip_error"),
    (("max_tip_error_m = 1.0e-3", "max_tip_error_m = [1.0e-3]"), "success.max_tip_error_m"),
    (("max_tip_error_m = 1.0e-3", "max_tip_error_m = true"), "success.max_tip_error_m"),
])
def test_bad_sweep_files_fail_before_any_case_runs(tmp_path, capsys, edit, field):
    old, new = edit
    assert old in TINY
    spec = _write(tmp_path, TINY.replace(old, new))
    with pytest.raises(FlexbaseError) as info:
        load_sweep(spec)
    message = str(info.value)
    assert message.startswith(field + ":") and "\n" not in message
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"flexbase: error: {message}"
    assert not out.exists()  # nothing ran, nothing was written


def test_points_outside_the_workspace_are_excluded_from_the_shares():
    data = {"robot": "paper-3r", "controllers": ["pinv-vs"],
            "start": {"x": [-0.9, 0.9, 15], "y": [-0.9, 0.9, 15]},
            "path": {"directions": [[-1.0, 0.0]], "lengths": [1.0], "durations": [9.0]}}
    sweep = sweep_from_dict(data, "grid")
    p = sweep.points
    # analytic: the reach is a disc of 0.9 m (inner reach 0), so a straight path is inside iff both ends are
    expected = (np.hypot(p[:, 0], p[:, 1]) < 0.9) & (np.hypot(p[:, 0] - 1.0, p[:, 1]) < 0.9)
    np.testing.assert_array_equal(reachable(sweep)[0], expected)
    cases = plan(sweep, reachable(sweep))
    assert len(cases) == expected.sum()
    assert {(c["x0"], c["y0"]) for c in cases.values()} == {tuple(q) for q in p[expected]}


@pytest.mark.parametrize("points", [[[0.7, 0.3], [0.5, 0.3]], [[0.7, 0.3], [0.6, 0.25], [0.55, 0.35], [0.75, 0.45]]])
def test_explicit_start_points_are_drawn_as_markers_of_one_size(tmp_path, monkeypatch, points):
    """Explicit points (not a grid) are markers of one size, whatever their spacing and count, and do not overlap."""
    import matplotlib.pyplot as plt

    from flexbase.analysis import sweep as sweeps

    figures = []
    monkeypatch.setattr(plt, "close", figures.append)  # keep the figures _map_figures draws
    edit = ("x = [0.55, 0.75, 3]\ny = [0.25, 0.35, 2]", f"points = {points}")
    sweep = load_sweep(_write(tmp_path, TINY.replace(*edit)))
    inside = reachable(sweep)
    cases = plan(sweep, inside)  # drawn from made-up records: the figures need no simulation
    records = {k: {"case_id": k, "error": None, "source": "", "summary": {
        "completed": True, "peak_base_deflection_m": 0.01 * (j + 1), "max_tip_error_m": 1e-4,
        "residual_base_deflection_m": 1e-4}} for j, k in enumerate(cases)}
    frame = sweeps.table(cases, records, sweep.criteria)
    sweeps.map_figures(sweep, frame, inside, sweeps.shares(sweep, frame, inside), tmp_path)
    assert len(figures) == 2 and (tmp_path / "success.png").exists() and (tmp_path / "peak_deflection.png").exists()
    for fig in figures:
        fig.canvas.draw()
        for ax in [a for a in fig.axes if a.get_xlabel() == "start x [m]"]:  # the panels, not the colour bar
            drawn = [c for c in ax.collections if len(c.get_offsets())]
            assert drawn and all(np.all(c.get_sizes() == sweeps.POINT_MARKER_SIZE) for c in drawn)
            pixels = ax.transData.transform(np.asarray(points))
            gaps = np.linalg.norm(pixels[:, None] - pixels[None], axis=-1)[np.triu_indices(len(points), 1)]
            assert np.sqrt(sweeps.POINT_MARKER_SIZE) * fig.dpi / 72 < gaps.min()  # marker diameter [px] < spacing


def test_case_ids_are_stable_and_unique(reference):
    spec, summary, frame = reference
    sweep = load_sweep(spec)
    ids = list(plan(sweep, reachable(sweep)))
    assert ids == list(plan(load_sweep(spec), reachable(sweep)))
    assert len(set(ids)) == len(ids) == summary["cases"] == len(frame) == 12
    assert list(frame.case_id) == ids


def test_the_real_sweep_measures_what_the_runs_did(real):
    out, summary, frame = real
    for name in ("success.png", "peak_deflection.png", "table.csv", "summary.json"):
        assert (out / name).stat().st_size > 0
    assert (frame.error == "").all()
    ok = frame.completed & (frame.max_tip_error_m <= 1e-3) & (frame.peak_base_deflection_m <= 0.02)
    np.testing.assert_array_equal(frame.success, ok)
    for s in summary["shares"]:
        rows = frame[frame.controller == s["controller"]]
        assert s["reachable_start_points"] == len(rows) and s["succeeded"] == rows.success.sum()
    for case_id in frame.case_id:  # each record made by run_case: the code's source, a whole SPEC summary
        record = json.loads((out / "cases" / f"{case_id}.json").read_text())
        assert record["source"] == source_hash() and record["summary"]["controller"] in COARSE["controllers"]
        assert is_summary(record["summary"])  # summarize's keys and kinds are SUMMARY_KINDS: a stored case is read


def test_the_tiny_sweep_draws_its_maps_and_counts_its_successes(reference):
    spec, summary, frame = reference
    for name in ("success.png", "peak_deflection.png", "table.csv", "summary.json"):
        assert (Path(spec).parent / "out" / name).stat().st_size > 0
    ok = frame.completed & (frame.max_tip_error_m <= 1e-3) & (frame.residual_base_deflection_m <= 1e-3)
    np.testing.assert_array_equal(frame.success, ok)
    assert 0 < ok.sum() < len(frame)  # the fake cases' numbers meet the criteria in some cases only
    for s in summary["shares"]:
        rows = frame[frame.controller == s["controller"]]
        assert s["reachable_start_points"] == 6 and s["succeeded"] == rows.success.sum()


def _copy_cases(reference, out) -> list[str]:
    """The reference's stored cases copied into ``out/cases``; their ids in plan order."""
    spec, _, frame = reference
    (out / "cases").mkdir(parents=True)
    for case_id in frame.case_id:
        (out / "cases" / f"{case_id}.json").write_text(
            (Path(spec).parent / "out" / "cases" / f"{case_id}.json").read_text()
        )
    return list(frame.case_id)


def test_a_case_that_raises_is_recorded_and_retried(reference, tmp_path):
    spec, _, frame = reference
    sweep = load_sweep(spec)
    cases = plan(sweep, reachable(sweep))
    bad = dict(next(iter(cases.values())))
    bad["layout"] = {**bad["layout"], "robot": "no-such-robot"}
    record = run_case(bad)
    assert record["summary"] is None and record["error"].startswith("FlexbaseError: robot:")
    # a stored error record is run again on the next sweep, the other cases are skipped
    out = tmp_path / "out"
    first = _copy_cases(reference, out)[0]
    (out / "cases" / f"{first}.json").write_text(json.dumps({"case_id": first, "summary": None, "error": "boom",
                                                             "source": source_hash()}))
    summary = run_sweep(sweep, out, workers=1, progress=False, plots=False, run=fake_case)
    assert summary["run_now"] == 1 and summary["skipped_already_stored"] == 11
    pd.testing.assert_frame_equal(_comparable(pd.read_parquet(out / "table.parquet")), _comparable(frame))


def test_cases_stored_by_other_code_are_run_again(reference, tmp_path):
    spec, _, frame = reference
    out = tmp_path / "out"
    ids = _copy_cases(reference, out)
    assert all(json.loads((out / "cases" / f"{i}.json").read_text())["source"] == source_hash() for i in ids)
    old = json.loads((out / "cases" / f"{ids[0]}.json").read_text())
    (out / "cases" / f"{ids[0]}.json").write_text(
        json.dumps({**old, "source": "0123456789abcdef"})
    )  # edited code since
    older = json.loads((out / "cases" / f"{ids[1]}.json").read_text())
    del older["source"]
    (out / "cases" / f"{ids[1]}.json").write_text(json.dumps(older))  # a record from before versions were stored
    summary = run_sweep(load_sweep(spec), out, workers=1, progress=False, plots=False, run=fake_case)
    assert summary["rerun_stored_by_other_source"] == 2 and summary["run_now"] == 2
    assert summary["skipped_already_stored"] == len(ids) - 2 and summary["source"] == source_hash()
    assert all(json.loads((out / "cases" / f"{i}.json").read_text())["source"] == source_hash() for i in ids[:2])
    pd.testing.assert_frame_equal(_comparable(pd.read_parquet(out / "table.parquet")), _comparable(frame))


def test_results_from_workers_running_other_code_are_not_mixed_in(reference, tmp_path, monkeypatch):
    import flexbase.analysis.sweep.run as sweep_run

    spec, _, frame = reference
    out = tmp_path / "out"
    _copy_cases(reference, out)
    # this process now has "other" code; the spawned workers still run the files on disk
    monkeypatch.setattr(sweep_run, "source_hash", lambda: "ffffffffffffffff")
    summary = run_sweep(load_sweep(spec), out, workers=1, progress=False, plots=True, run=fake_case)
    assert summary["rerun_stored_by_other_source"] == summary["run_now"] == len(frame) == summary["errors"]
    table = pd.read_parquet(out / "table.parquet")
    assert (~table.success).all() and table.completed.isna().all()
    assert (table.error == f"the worker ran flexbase source {source_hash()}, this machine has ffffffffffffffff").all()


INTERRUPTED = """
import sys
from flexbase.analysis.sweep import load_sweep, run_sweep
from sweep_cases import fake_case
try:
    run_sweep(load_sweep(sys.argv[1]), sys.argv[2], workers=1, progress=False, plots=False, run=fake_case)
except KeyboardInterrupt:
    sys.exit("interrupted")
"""


def test_interrupted_and_resumed_equals_uninterrupted(reference, tmp_path):
    """Ctrl-C (SIGINT) of a sweep process once 3 cases are stored (each takes 0.3 s), then a second sweep: the
    stored cases are kept as they were, the rest run, and the table is the uninterrupted one."""
    spec, _, frame = reference
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path), "SWEEP_CASES_SECONDS": "0.3"}
    proc = subprocess.Popen([sys.executable, "-c", INTERRUPTED, str(spec), str(out)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 1800  # the child may compile first (a cold cache): no timing decides the outcome
    while len(list((out / "cases").glob("*.json"))) < 3 and time.time() < deadline and proc.poll() is None:
        time.sleep(0.02)
    assert proc.poll() is None and len(list((out / "cases").glob("*.json"))) >= 3, "the sweep never stored 3 cases"
    proc.send_signal(signal.SIGINT)  # Ctrl-C
    _, err = proc.communicate(timeout=120)
    stored = sorted((out / "cases").glob("*.json"))
    assert proc.returncode == 1 and "interrupted" in err.splitlines(), (proc.returncode, err)
    assert 3 <= len(stored) < len(frame)
    assert not list((out / "cases").glob(".flexbase-tmp-*"))  # no half-written record left
    before = {p.name: p.read_text() for p in stored}
    summary = run_sweep(load_sweep(spec), out, workers=2, progress=False, plots=False, run=fake_case)
    assert summary["skipped_already_stored"] == len(stored) and summary["run_now"] == len(frame) - len(stored)
    assert all((out / "cases" / name).read_text() == text for name, text in before.items())  # not run again
    pd.testing.assert_frame_equal(_comparable(pd.read_parquet(out / "table.parquet")), _comparable(frame))
    pd.testing.assert_frame_equal(
        _comparable(pd.read_csv(out / "table.csv", keep_default_na=False, na_values=[""])),
        _comparable(pd.read_csv(Path(spec).parent / "out" / "table.csv", keep_default_na=False, na_values=[""])),
    )


def test_an_unreadable_case_file_is_run_again_and_reported(reference, tmp_path):
    """Six kinds of unreadable file, one in each of six case files, all found and run again by one sweep: not
    JSON, not a record, and well-formed records of this code whose summary is not one (a key missing, a metric as a
    string)."""
    spec, _, frame = reference
    out = tmp_path / "out"
    ids = _copy_cases(reference, out)
    record = json.loads((out / "cases" / f"{ids[0]}.json").read_text())
    wrong = [{**record, "case_id": case_id, "summary": summary} for case_id, summary in (
        (ids[4], {"completed": True}),
        (ids[5], {**record["summary"], "max_tip_error_m": "0.001"}),
    )]
    contents = [b"[]", b"\xff\xfe not utf-8", b'{"case_id": "x", "source": "y"}', b"{half",
                *(json.dumps(r).encode() for r in wrong)]
    spoiled = ids[: len(contents)]
    for case_id, content in zip(spoiled, contents):
        (out / "cases" / f"{case_id}.json").write_bytes(content)
    summary = run_sweep(load_sweep(spec), out, workers=1, progress=False, plots=False, run=fake_case)
    assert (
        summary["rerun_unreadable"] == len(contents)
        and summary["run_now"] == len(contents)
        and summary["skipped_already_stored"] == len(frame) - len(contents)
    )
    for case_id in spoiled:
        assert json.loads((out / "cases" / f"{case_id}.json").read_text())["summary"]["completed"] is True
    pd.testing.assert_frame_equal(_comparable(pd.read_parquet(out / "table.parquet")), _comparable(frame))


def test_two_sweeps_into_one_folder_run_each_case_once(tmp_path, monkeypatch):
    """Two sweeps started together into one folder (threads of this process: flock locks conflict between them
    too), each with one worker process; no case runs before both workers have started one (so both sweeps read the
    folder before anything was stored: they overlap)."""
    (tmp_path / "barrier").mkdir()
    monkeypatch.setenv("SWEEP_CASES_BARRIER", str(tmp_path / "barrier"))
    monkeypatch.setenv("SWEEP_CASES_SECONDS", "0.05")
    spec = _write(tmp_path, TINY)
    out = tmp_path / "out"
    sweep = load_sweep(spec)
    results = [{}, {}]
    threads = [
        threading.Thread(target=lambda r=r: r.update(run_sweep(sweep, out, workers=1, progress=False, plots=False,
                                                               run=fake_case)))
        for r in results
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=300)
    assert not any(t.is_alive() for t in threads), "a sweep did not finish within 300 s"
    a, b = results
    cases = a["cases"]
    assert a["run_now"] + b["run_now"] == cases  # every case simulated once, by one of them
    assert a["run_now"] > 0 and b["run_now"] > 0  # shared
    for r in results:
        assert r["run_now"] + r["run_by_another_process"] + r["skipped_already_stored"] == cases and r["errors"] == 0
    assert a["skipped_already_stored"] == b["skipped_already_stored"] == 0  # they overlapped
    assert a["shares"] == b["shares"]
    assert len(list((out / "cases").glob("*.json"))) == cases


@pytest.mark.parametrize("stored", [True, False])
def test_a_case_held_by_another_process_is_waited_for_then_taken_or_run(reference, tmp_path, stored):
    """A case whose lock another process holds is skipped, waited for once the sweep's own cases are stored, then
    taken from its stored record; if that process stored none (it died), the sweep runs the case itself."""
    import fcntl

    spec, _, frame = reference
    out = tmp_path / "out"
    (out / "cases").mkdir(parents=True)
    other = frame.case_id[0]
    fd = os.open(out / "cases" / f"{other}.lock", os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX)  # this test is the other process
    result = {}
    runner = threading.Thread(
        target=lambda: result.update(run_sweep(load_sweep(spec), out, workers=1, progress=False, plots=False,
                                               run=fake_case)),
        daemon=True,
    )
    runner.start()
    try:
        deadline = time.time() + 300
        while len(list((out / "cases").glob("*.json"))) < len(frame) - 1 and time.time() < deadline:
            time.sleep(0.05)
        assert not (out / "cases" / f"{other}.json").exists()  # skipped while held
        if stored:
            (out / "cases" / f"{other}.json").write_text(
                (Path(spec).parent / "out" / "cases" / f"{other}.json").read_text()
            )
    finally:
        os.close(fd)
    runner.join(timeout=300)
    assert not runner.is_alive(), "the sweep did not finish within 300 s of the lock's release"
    assert result["run_by_another_process"] == int(stored) and result["run_now"] == len(frame) - int(stored)
    pd.testing.assert_frame_equal(_comparable(pd.read_parquet(out / "table.parquet")), _comparable(frame))


def test_zero_workers_is_refused_before_any_folder_exists(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["sweep", str(_write(tmp_path, TINY)), "--out", str(out), "--workers", "0"]) == 2
    assert capsys.readouterr().err.strip() == "flexbase: error: --workers: must be a whole number >= 1, got 0"
    assert not out.exists()


def test_a_repeated_controller_runs_once(tmp_path):
    sweep = load_sweep(_write(tmp_path, TINY.replace('["pinv-vs", "pinv"]', '["pinv-vs", "pinv", "pinv-vs"]')))
    assert sweep.controllers == ("pinv-vs", "pinv")


@pytest.mark.parametrize(
    "edit, field",
    [
        (("x = [0.55, 0.75, 3]", "x = [0.55, 0.75, 100001]"), "start.x: 100001 start points; allowed: at most 100000"),
        (
            ("y = [0.25, 0.35, 2]", "y = [0.25, 0.35, 40000]"),
            "start.x, start.y: 120000 start points; allowed: at most 100000",
        ),
    ],
)
def test_sweep_grids_are_bounded(tmp_path, edit, field):
    with pytest.raises(FlexbaseError, match="^" + re.escape(field)):
        load_sweep(_write(tmp_path, TINY.replace(*edit)))


@pytest.fixture(scope="module")
def cluster():
    """Two worker processes, each case taking 0.2 s there (long enough to kill a worker mid-sweep)."""
    from distributed import LocalCluster

    before = os.environ.get("SWEEP_CASES_SECONDS")
    os.environ["SWEEP_CASES_SECONDS"] = "0.2"  # read by the worker processes, which inherit it when they start
    try:
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
            yield c
    finally:
        if before is None:
            del os.environ["SWEEP_CASES_SECONDS"]
        else:
            os.environ["SWEEP_CASES_SECONDS"] = before


def test_dask_local_cluster_gives_the_local_table(reference, cluster, tmp_path):
    spec, summary, frame = reference
    got = run_sweep(
        load_sweep(spec), tmp_path / "out", scheduler=cluster.scheduler_address, progress=False, plots=False,
        run=fake_case,
    )
    pd.testing.assert_frame_equal(_comparable(pd.read_parquet(tmp_path / "out" / "table.parquet")), _comparable(frame))
    assert got["shares"] == summary["shares"]


def test_a_worker_killed_mid_sweep_loses_and_duplicates_nothing(reference, cluster, tmp_path):
    from distributed import Client

    _, _, frame = reference
    spec = _write(tmp_path, TINY.replace("durations = [1.0]", "durations = [1.0, 4.0]"))  # twice the cases
    out = tmp_path / "out"
    with Client(cluster.scheduler_address) as client:
        pids = list(client.run(os.getpid).values())
    result = {}
    runner = threading.Thread(
        target=lambda: result.update(
            run_sweep(load_sweep(spec), out, scheduler=cluster.scheduler_address, progress=False, plots=False,
                      run=fake_case)
        )
    )
    runner.start()
    deadline = time.time() + 120
    while not list((out / "cases").glob("*.json")) and time.time() < deadline:
        time.sleep(0.01)
    done_at_kill = len(list((out / "cases").glob("*.json")))
    os.kill(pids[0], signal.SIGKILL)
    runner.join(timeout=300)
    assert not runner.is_alive()
    table = pd.read_parquet(out / "table.parquet")
    assert 1 <= done_at_kill < len(table)  # the kill happened mid-sweep
    assert table.case_id.is_unique and len(table) == 2 * len(frame) and result["errors"] == 0 and table.completed.all()
    assert len(list((out / "cases").glob("*.json"))) == len(table)
    # the T = 1 s cases are the reference's cases (same ids) with the same numbers
    pd.testing.assert_frame_equal(_comparable(table[table.duration == 1.0]), _comparable(frame))


DASK_SWEEP = """
import json, sys
from flexbase.analysis.sweep import load_sweep, run_sweep
from sweep_cases import fake_case
print(json.dumps(run_sweep(load_sweep(sys.argv[1]), sys.argv[2], scheduler=sys.argv[3], progress=False, plots=False,
                           run=fake_case)))
"""


@pytest.mark.parametrize("clusters", [1, 2])
def test_two_sweeps_on_dask_into_one_folder_run_each_case_once(reference, tmp_path, monkeypatch, clusters):
    """Two ``run_sweep`` processes on Dask into one folder: each case runs once, both get the whole table.

    ``clusters``: both sweeps on one cluster, or each on its own (two clusters sharing a file system; no task of
    one can stand for the other's).  The clusters' workers are threads of this process, so ``fake_case`` there
    records every case run (``sweep_cases.RAN``) and holds the cases until both sweeps are connected (so they
    overlap).  Each sweep is a subprocess with a timeout: the test fails instead of hanging."""
    from contextlib import ExitStack

    from distributed import LocalCluster

    spec, _, frame = reference
    sweep = load_sweep(spec)
    planned = list(plan(sweep, reachable(sweep)))
    ran = []

    def both_connected():
        deadline = time.time() + 60
        while sum(len(set(c.scheduler.clients) - {"fire-and-forget"}) for c in started) < 2 and time.time() < deadline:
            time.sleep(0.05)

    monkeypatch.setattr(sweep_cases, "RAN", ran)
    monkeypatch.setattr(sweep_cases, "WAIT", both_connected)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    with ExitStack() as stack:
        started = [stack.enter_context(LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                                    protocol="tcp://", dashboard_address=None))
                   for _ in range(clusters)]
        runs = [subprocess.Popen([sys.executable, "-c", DASK_SWEEP, str(spec), str(out),
                                  started[i % clusters].scheduler_address], env=env, stdout=subprocess.PIPE, text=True)
                for i in range(2)]
        deadline = time.time() + 240
        try:
            outputs = [p.communicate(timeout=max(deadline - time.time(), 1))[0] for p in runs]
        finally:
            for p in runs:
                p.kill()
    assert [p.returncode for p in runs] == [0, 0]
    a, b = (json.loads(o.strip().splitlines()[-1]) for o in outputs)
    cases = len(frame)
    assert len(planned) == cases and sorted(ran) == sorted(planned)  # every case run exactly once in all
    assert a["run_now"] + b["run_now"] == cases and a["run_now"] > 0 and b["run_now"] > 0  # shared
    for r in (a, b):
        assert r["run_now"] + r["run_by_another_process"] == cases and r["skipped_already_stored"] == 0
        assert r["errors"] == 0 and sum(s["completed"] for s in r["shares"]) == cases  # its whole table
    assert a["shares"] == b["shares"]
    pd.testing.assert_frame_equal(_comparable(pd.read_parquet(out / "table.parquet")), _comparable(frame))


def test_pinv_vs_succeeds_on_a_clearly_larger_share_than_extended_jacobian(real):
    """The issue's claim on a coarse grid over the start points of the paper's 1 m path (T = 9 s, short settle)."""
    _, summary, _ = real
    share = summary["share_by_controller"]
    assert summary["errors"] == 0 and summary["shares"][0]["reachable_start_points"] >= 20
    assert share["pinv-vs"] >= share["extended-jacobian"] + 0.4


def test_the_shipped_sweep_covers_the_workspace_at_20_by_20_or_finer():
    sweep = load_sweep("paper-3r-workspace")
    assert "paper-3r-workspace" in builtin_sweeps()
    assert sweep.grid[0] >= 20 and sweep.grid[1] >= 20
    assert sweep.points[:, 0].min() <= -0.9 and sweep.points[:, 0].max() >= 0.9
    assert sweep.points[:, 1].min() <= -0.9 and sweep.points[:, 1].max() >= 0.9
    assert set(sweep.controllers) == {"pinv-vs", "pinv", "extended-jacobian"}
    assert set(sweep.durations) == {9.0, 3.0}
    np.testing.assert_allclose(sweep.displacements, [[-1.0, 0.0]])
    assert len(sweep.points) * len(sweep.durations) * len(sweep.controllers) >= 2400


def test_a_huge_direction_is_the_same_direction(tmp_path):
    """[-1e308, 0] is the direction [-1, 0] (its norm overflows to inf: without scaling first, a zero-length path)."""
    sweep = load_sweep(_write(tmp_path, TINY))
    huge = load_sweep(_write(tmp_path, TINY.replace("[[-1.0, 0.0]]", "[[-1e308, 0.0]]"), "huge.toml"))
    np.testing.assert_array_equal(huge.displacements, [[-0.3, 0.0]])
    assert list(plan(huge, reachable(huge))) == list(plan(sweep, reachable(sweep)))
    tiny = load_sweep(_write(tmp_path, TINY.replace("[[-1.0, 0.0]]", "[[-5e-324, 0.0]]"), "tiny.toml"))  # subnormal
    np.testing.assert_array_equal(tiny.displacements, [[-0.3, 0.0]])


def test_a_large_grid_shows_the_progress_of_its_set_up(tmp_path, capsys):
    """500 start points (the bound from which the set-up reports): a progress line per stage, its last one whole."""
    grid = TINY.replace("x = [0.55, 0.75, 3]", "x = [0.55, 0.75, 25]").replace("y = [0.25, 0.35, 2]",
                                                                                "y = [0.25, 0.35, 20]")
    load_sweep(_write(tmp_path, grid), progress=True)
    lines = capsys.readouterr().err.splitlines()
    for stage in ("paths in the workspace", "start configurations"):
        last = [line for line in lines if line.startswith(f"sweep tiny: {stage}: ")][-1]
        assert last.startswith(f"sweep tiny: {stage}: 500/500 done, ")
    load_sweep(_write(tmp_path, TINY), progress=True)  # 6 points: quiet
    assert capsys.readouterr().err == ""


def test_a_killed_writers_leftovers_in_the_cases_folder_are_removed(reference, tmp_path):
    """A temporary record of a dead process of this host (a sweep killed while storing) goes at the next sweep into
    the folder; one of a live process stays."""
    from flexbase.results import store

    out = tmp_path / "out"
    _copy_cases(reference, out)
    dead = subprocess.Popen([sys.executable, "-c", ""])
    dead.wait()
    tag = f"{store.TMP}{store._HOST}@"
    (out / "cases" / f"{tag}{dead.pid}-1-{reference[2].case_id[0]}.json").write_text('{"half')
    (out / "cases" / f"{tag}{os.getpid()}-1-x.json").write_text("{")
    run_sweep(load_sweep(reference[0]), out, workers=1, progress=False, plots=False, run=fake_case)
    assert [p.name for p in (out / "cases").glob(store.TMP + "*")] == [f"{tag}{os.getpid()}-1-x.json"]
