"""Result folders: written as one set (nothing stale, nothing half-written), locked, re-runnable from their settings,
interrupted runs written as such (Ctrl-C: exit 130), warnings in summary.json and on stderr."""

import fcntl
import json
import os
import pty
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest
import tomllib
from conftest import ROOT

import flexbase
from flexbase.cli import main
from flexbase.controllers import controllers
from flexbase.files import shipped_files
from flexbase.loop.metrics import SUMMARY_KEYS
from flexbase.loop.scenario import load_scenario
from flexbase.loop.simulate import simulate
from flexbase.results import io, store

#: SPEC section 6's defaults of the keys paper-fast.toml does not give (the scenario file's own layout).
SPEC_DEFAULTS = {"initial": {"xi": [0.0], "vb": [0.0]},
                 "simulation": {"substeps": 1, "max_joint_speed": 1000.0, "base_acceleration": "model",
                                "accel_noise": 0.0, "velocity_noise": 0.0, "seed": 0}}


def _files(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.name != store.LOCK}


@pytest.fixture(scope="module")
def fast():
    """paper-fast's result, simulated once."""
    scenario = load_scenario("paper-fast")
    return scenario, simulate(scenario)


def test_settings_say_the_scenario_file_and_rerunning_a_folder_reproduces_it(tmp_path, capsys):
    first = tmp_path / "first"
    assert main(["run", "paper-fast", "--out", str(first)]) == 0
    summary = json.loads((first / "summary.json").read_text())
    assert summary["flexbase_version"] == flexbase.__version__ and summary["warnings"] == []
    toml = tomllib.loads(shipped_files("scenarios")["paper-fast"].read_text())
    settings = summary["settings"]
    for key in ("robot", "controller", "plant", "settle", "control_rate"):
        assert settings[key] == toml[key]
    for table in ("initial", "path"):
        assert settings[table] == {**toml[table], **SPEC_DEFAULTS.get(table, {})}
    assert settings["gains"] == {
        "kp": [20000.0, 20000.0],
        "kv": [200.0, 200.0],
        "g_b": [[30.0]],
        "b_b_threshold": 1.0e4,
        "vs_cutoff": 0.0,  # the paper's rule alone, as the file gives b_b_threshold
    }
    assert settings["simulation"] == SPEC_DEFAULTS["simulation"]
    assert (first / "figure.png").exists()
    before = (first / "timeseries.csv").read_bytes()
    # re-run the folder into itself, without plots: the same numbers, and the old figure is gone
    assert main(["run", str(first), "--out", str(first), "--no-plots"]) == 0
    assert sorted(p.name for p in first.iterdir()) == [store.LOCK, "summary.json", "timeseries.csv"]
    assert (first / "timeseries.csv").read_bytes() == before
    again = json.loads((first / "summary.json").read_text())
    assert again["settings"] == settings and again["scenario"] == "paper-fast"


def test_a_second_writer_is_refused_and_changes_nothing(tmp_path, capsys, fast):
    out = tmp_path / "busy"
    io.write_run(fast[1], out, plots=False)
    before = _files(out)
    fd = os.open(out / store.LOCK, os.O_RDWR)  # another process's lock: a separate open file description
    fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        assert main(["run", "paper-fast", "--out", str(out)]) == 2
    finally:
        os.close(fd)
    err = capsys.readouterr().err.strip()
    assert err == (
        f"flexbase: error: --out: {out} is being written by another flexbase process (it holds {out / store.LOCK}); "
        "allowed: wait for it to finish, or another folder"
    )
    assert _files(out) == before


def test_ctrl_c_while_the_files_are_written_leaves_the_earlier_set(tmp_path, fast, monkeypatch):
    scenario, result = fast
    out = tmp_path / "run"
    io.write_run(result, out, plots=False, scenario=scenario)
    before = _files(out)

    def interrupted(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr("flexbase.results.plots.run_figure", interrupted)
    with pytest.raises(KeyboardInterrupt):
        io.write_run(result, out, plots=True, scenario=scenario)
    assert _files(out) == before  # no figure, no temporary file, the old set intact


def test_ctrl_c_during_the_renames_waits_for_the_whole_set(tmp_path, fast, monkeypatch):
    scenario, result = fast
    out = tmp_path / "run"
    io.write_run(result, out, plots=False, scenario=scenario)
    (out / "figure.png").write_bytes(b"an earlier run's figure")
    replace, calls = os.replace, []

    def replace_after_ctrl_c(src, dst):
        if not calls:
            os.kill(os.getpid(), signal.SIGINT)
        calls.append(dst)
        replace(src, dst)

    monkeypatch.setattr(os, "replace", replace_after_ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        io.write_run(result, out, plots=False, scenario=scenario)
    assert [os.path.basename(c) for c in calls] == ["timeseries.csv", "summary.json"]  # summary.json last
    assert sorted(_files(out)) == ["summary.json", "timeseries.csv"]
    assert len(pd.read_csv(out / "timeseries.csv")) == len(result.t)


def _dead_pid() -> int:
    """The id of a process that ran and ended (not reused within the test: ids are handed out in turn)."""
    child = subprocess.Popen([sys.executable, "-c", ""])
    child.wait()
    return child.pid


def test_leftovers_of_a_killed_writer_are_removed(tmp_path, fast):
    """A killed writer's temporary folder and file (this host, a dead process) are removed by the next run into the
    folder, and by a run into a sibling folder (the default results/ root); a live process's are kept."""
    tag = f"{store.TMP}{store._HOST}@"
    dead, live = f"{tag}{_dead_pid()}", f"{tag}{os.getppid()}"
    for folder in (tmp_path / "run", tmp_path / "other"):
        (folder / dead).mkdir(parents=True)
        (folder / dead / "timeseries.csv").write_text("t\n0\n")
        (folder / f"{dead}-7-summary.json").write_text("{")
        (folder / f"{live}-7-summary.json").write_text("{")
    io.write_run(fast[1], tmp_path / "run", plots=False)
    assert sorted(_files(tmp_path / "run")) == [f"{live}-7-summary.json", "summary.json", "timeseries.csv"]
    assert sorted(p.name for p in (tmp_path / "other").iterdir()) == [f"{live}-7-summary.json"]


def test_ctrl_c_during_the_run_writes_complete_files_marked_interrupted(tmp_path):
    """A real Ctrl-C (SIGINT) to `flexbase run` on a terminal, once its progress line shows the loop running."""
    out = tmp_path / "run"
    primary, secondary = pty.openpty()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.Popen([sys.executable, "-m", "flexbase.cli", "run", "paper-slow", "--plant", "mujoco",
                             "--duration", "300", "--no-plots", "--out", str(out)],
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=secondary, env=env)
    os.close(secondary)
    seen, deadline = b"", time.time() + 180
    while b"s simulated" not in seen and time.time() < deadline:
        seen += os.read(primary, 1024)
    proc.send_signal(signal.SIGINT)
    stdout, _ = proc.communicate(timeout=120)
    os.close(primary)
    assert proc.returncode == 130, stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["completed"] is False
    frame = pd.read_csv(out / "timeseries.csv")
    assert 0 < summary["t_end"] < 303.0 and frame.t.iloc[-1] == pytest.approx(summary["t_end"])
    assert len(frame) == round(summary["t_end"] * 1000) + 1 and np.isfinite(frame.to_numpy()).all()


def test_log_rate_keeps_every_nth_control_sample(fast):
    scenario, full = fast
    logged = simulate(scenario.replace(log_rate=100.0))
    assert len(logged.t) == 601 == scenario.log_rows // 10 + 1
    for name in ("t", "xi", "q", "tau", "tip", "det_jvs"):
        np.testing.assert_array_equal(getattr(logged, name), getattr(full, name)[::10])
    assert scenario.replace(log_rate=100.0).settings()["simulation"]["log_rate"] == 100.0


def test_warnings_go_to_the_summary_and_stderr(tmp_path, capsys):
    """A torque limit of 1e-6 N m: the arm hardly moves, the tip misses the path; a settle shorter than the residual
    window."""
    text = shipped_files("scenarios")["paper-fast"].read_text().replace("settle = 3.0", "settle = 0.5")
    path = tmp_path / "weak.toml"
    path.write_text(text + "\n[simulation]\ntorque_limit = 1e-6\n")
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--no-plots"]) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["max_tip_error_m"] > 0.9  # the 1 m path, hardly started
    fields = [w.split(":")[0] for w in summary["warnings"]]
    assert fields == ["settle", "max_tip_error_m", "simulation.torque_limit"]
    err = capsys.readouterr().err
    assert all(f"flexbase: warning: {w}" in err for w in summary["warnings"])


def test_a_large_csv_is_warned_before_the_run(fast, tmp_path):
    """The CSV size estimate is within a factor 2 of the file a run writes; a run whose CSV would pass
    CSV_WARN_BYTES (paper-fast for 2000 s: about 1 GB) is warned of before it starts."""
    scenario, result = fast
    io.write_run(result, tmp_path, plots=False)
    written = (tmp_path / "timeseries.csv").stat().st_size
    assert written / 2 < io.csv_size(scenario) < 2 * written
    assert not any(w.startswith("timeseries.csv") for w in io.start_warnings(scenario))  # 12 s: a few MiB
    long = scenario.replace(duration=2000.0)
    assert io.csv_size(long) > io.CSV_WARN_BYTES
    (warning,) = [w for w in io.start_warnings(long) if w.startswith("timeseries.csv")]
    assert "log_rate" in warning


def test_the_memory_estimate_bounds_what_a_run_allocates(fast):
    """Python's allocation tracer (numpy reports its buffers to it) sees at most the estimate while simulating and
    writing."""
    import tempfile
    import tracemalloc

    scenario = fast[0]
    tracemalloc.start()
    try:
        result = simulate(scenario)
        with tempfile.TemporaryDirectory() as folder:
            io.write_run(result, folder, plots=False)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    estimate = scenario.memory_estimate()
    assert estimate / 4 < peak <= estimate


def test_log_rate_decimates_while_simulating(fast):
    """With log_rate the loop logs into the smaller log: the run allocates within the decimated estimate, a fraction
    of the full one (a log decimated after the run would allocate the full log first)."""
    import tracemalloc

    scenario = fast[0].replace(log_rate=50.0)
    assert scenario.memory_estimate() < fast[0].memory_estimate() / 10
    tracemalloc.start()
    try:
        result = simulate(scenario)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert len(result.t) == scenario.log_rows and peak <= scenario.memory_estimate()


def test_a_full_disk_leaves_the_earlier_file_and_says_so_in_one_line(tmp_path, fast, capsys, monkeypatch):
    """The page of `flexbase view` on a disk that fills up half-way through it: exit 2, one line naming the file, the
    earlier page unchanged (never an empty or truncated one), no temporary file left."""
    import errno
    import pathlib

    out = tmp_path / "run"
    io.write_run(fast[1], out, plots=False, scenario=fast[0])
    (out / "view.html").write_text("an earlier page")
    write = pathlib.Path.write_text

    def full(self, text, *args, **kwargs):
        write(self, text[: len(text) // 2], *args, **kwargs)
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(pathlib.Path, "write_text", full)
    assert main(["view", str(out)]) == 2
    assert capsys.readouterr().err.strip() == (
        f"flexbase: error: --out: cannot write {out / 'view.html'}: No space left on device"
    )
    monkeypatch.undo()
    assert (out / "view.html").read_text() == "an earlier page"
    assert not [p for p in out.iterdir() if p.name.startswith(store.TMP)]


def test_the_figure_of_a_long_run_draws_a_bounded_envelope_of_every_signal(tmp_path, monkeypatch):
    """A run of 10^6 samples: every line of figure.png has at most ~MAX_LINE_POINTS points and keeps the series'
    extremes (its minimum and maximum, the first and last sample); a shorter series is drawn whole."""
    import types

    import matplotlib.pyplot as plt

    from flexbase.results import plots

    n = 1_000_000
    t = np.linspace(0.0, 1000.0, n)
    rng = np.random.default_rng(3)
    wave = lambda width: np.sin(t[:, None] * (1 + np.arange(width))) + 1e-3 * rng.standard_normal((n, width))  # noqa: E731
    result = types.SimpleNamespace(
        t=t, tip=wave(2), tip_des=wave(2), xi=wave(1), arm_com_acc=wave(2), dq=wave(3), det_jvs=wave(1)[:, 0],
        vs_active=np.ones(n), tip_err=np.abs(wave(1)[:, 0]), info=types.SimpleNamespace(duration=900.0),
        scenario="long", controller="pinv-vs", plant="pinocchio", completed=True, message="",
    )
    result.xi[123_457, 0] = 5.0  # one spike: an envelope keeps it, plain striding would not
    figures = []
    monkeypatch.setattr(plt, "close", figures.append)
    plots.run_figure(result, tmp_path / "figure.png")
    (fig,) = figures
    lines = [line for ax in fig.axes for line in ax.get_lines() if len(line.get_xdata()) > 2]
    assert len(lines) == 2 + 1 + 2 + 3 + 1 + 1
    for line in lines:
        assert len(line.get_xdata()) <= plots.MAX_LINE_POINTS + 100
    xi_line = fig.axes[1].get_lines()[0]
    assert xi_line.get_ydata().max() == 5.0 * 1e3 and xi_line.get_ydata().min() == (result.xi * 1e3).min()
    assert xi_line.get_xdata()[0] == t[0] and xi_line.get_xdata()[-1] == t[-1]
    short = np.arange(10.0)
    np.testing.assert_array_equal(plots.shown(short), np.arange(10))


#: The package's own controllers (a test module may register more in this process).
PACKAGE_CONTROLLERS = [n for n, law in controllers().items()
                       if law.compiled_function.__module__.startswith("flexbase.")]


@pytest.mark.parametrize("name", PACKAGE_CONTROLLERS)
def test_every_controllers_result_folder_reruns_bit_for_bit(tmp_path, name):
    """summary.json's settings hold every gain that ran (G_b and the gain rule's too: G_b left to the rule here), as
    numbers; `flexbase run DIR` reproduces the folder: the same timeseries.csv, byte for byte, and summary.json."""
    scenario = load_scenario("paper-fast").replace(controller=name, G_b=None, duration=0.4, settle=0.2)
    result = simulate(scenario)
    io.write_run(result, tmp_path / "a", plots=False, scenario=scenario)
    first = json.loads((tmp_path / "a" / "summary.json").read_text())
    gains = first["settings"]["gains"]
    law = controllers()[name]
    assert set(gains) == {"kp", "kv", "g_b", "b_b_threshold", "vs_cutoff", *(g.name for g in law.gains)}
    assert all(np.isfinite(v).all() for v in map(np.asarray, gains.values())), gains
    assert gains["g_b"] == result.info.G_b.tolist() and np.all(np.asarray(gains["g_b"]) > 0)  # the rule's, k x k
    assert main(["run", str(tmp_path / "a"), "--out", str(tmp_path / "b"), "--no-plots"]) in (0, 3)
    assert (tmp_path / "b" / "timeseries.csv").read_bytes() == (tmp_path / "a" / "timeseries.csv").read_bytes()
    again = json.loads((tmp_path / "b" / "summary.json").read_text())
    for timing in ("wall_time_s", "compile_time_s"):  # how long, not what
        first.pop(timing), again.pop(timing)
    for summary in (first, again):  # optimal's and mpc's solve times too
        for timing in ("solve_time_s", "solve_time_median_s", "solve_time_max_s"):
            (summary["ocp"] or {}).pop(timing, None)
    assert again == first


def _readme_table(text: str) -> list[tuple[list[str], str]]:
    """(keys, meaning) of each row of the README's summary.json table."""
    section = text.split("## What the reported numbers mean (`summary.json`)")[1].split("\n## ")[0]
    rows = [line.split(" | ") for line in section.splitlines() if line.startswith("| `")]
    return [(re.findall(r"`([a-z_]+)`", cells[0]), cells[1]) for cells in rows]


def _formats_table(text: str) -> list[tuple[list[str], str]]:
    """(keys, meaning) of each row of docs/formats.rst's summary.json list-table."""
    section = text.split("``summary.json`` is one object:")[1].split("\n\n")[2]  # after the directive's options
    rows = section.split("   * - ")[2:]  # the first is empty, the second the header
    return [(re.findall(r"``([a-z_]+)``", row.split("\n")[0]), " ".join(row.split())) for row in rows]


def test_summary_keys_are_the_declared_ones_and_both_tables_list_each_with_its_unit(tmp_path):
    """summary.json's keys, in order, are metrics.SUMMARY_KEYS; the README's table and docs/formats.rst's name each
    exactly once, with its unit in brackets where it has one."""
    scenario = load_scenario("paper-fast").replace(duration=0.2, settle=0.1)
    summary = io.write_run(simulate(scenario), tmp_path, plots=False, scenario=scenario)
    assert list(summary) == list(SUMMARY_KEYS)
    root = ROOT
    for doc, table in (("README.md", _readme_table), ("docs/formats.rst", _formats_table)):
        rows = table((root / doc).read_text())
        keys = [k for row_keys, _ in rows for k in row_keys]
        assert sorted(keys) == sorted(SUMMARY_KEYS), (doc, set(keys) ^ set(SUMMARY_KEYS))
        for row_keys, meaning in rows:
            for key in row_keys:
                unit = SUMMARY_KEYS[key].unit
                assert not unit or f"[{unit}]" in meaning, (doc, key, unit, meaning)


def test_the_csv_estimates_count_the_columns_written(tmp_path, fast):
    """Scenario.log_columns (the memory and CSV-size estimates) is the header's length."""
    scenario, result = fast
    io.write_run(result, tmp_path, plots=False)
    header = (tmp_path / "timeseries.csv").read_text().split("\n", 1)[0].split(",")
    assert len(header) == scenario.log_columns == len(set(header))
    assert list(result.columns()) == header
