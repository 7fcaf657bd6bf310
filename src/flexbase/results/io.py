"""Results on disk: ``timeseries.csv`` and ``summary.json`` exactly as SPEC section 5 says, written so nothing is
half-written.

Every file is written under a temporary name in its own folder and renamed
into place (:func:`os.replace`), so a reader sees the old file or the new
one, never a mix.  A run folder is written as a set (:func:`publish`): the
new files go to a temporary folder inside it, then ``summary.json`` is
removed, every other file renamed into place, earlier run files this run
does not write (e.g. an old ``figure.png`` after ``--no-plots``) removed,
and ``summary.json`` renamed in last.  A folder with a ``summary.json``
therefore always holds one complete set.  Ctrl-C while the temporary files
are written leaves nothing new (they are removed); during the renames it is
held back until they are done.  A folder being written is locked
(:func:`locked`: ``fcntl.flock`` on ``OUT/.flexbase.lock``); a second writer
is refused with a one-line error naming the folder.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import signal
import threading
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..errors import FlexbaseError

#: Lock file of a folder being written.
LOCK = ".flexbase.lock"
#: Name prefix of temporary files and folders (left over only by a killed process; the next writer removes them).
TMP = ".flexbase-tmp-"
#: The files of a ``flexbase run`` folder: each run writes a subset and removes the rest.
RUN_FILES = ("timeseries.csv", "figure.png", "summary.json")
#: A share of the path length: a larger max tip error is warned about.
TIP_ERROR_SHARE = 0.01
#: timeseries.csv sizes above this are warned about before the run [bytes].
CSV_WARN_BYTES = 100 * 2**20
#: Characters per CSV value (17 significant digits, sign, exponent, comma), for the size estimate.
CSV_CHARS = 24

_held: dict[Path, int] = {}  # folders this process holds the lock of -> the lock file's descriptor


def check_out(out: str | Path) -> Path:
    """Check, without creating anything, that folder ``out`` can be created or written; a one-line error if not."""
    path = Path(out)
    probe = path
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise FlexbaseError(f"--out: cannot create {path}: {probe} is a file, not a folder")
    if not os.access(probe, os.W_OK):
        raise FlexbaseError(f"--out: cannot create {path}: {probe} is not writable")
    return path


def prepare_dir(out: str | Path) -> Path:
    """Create ``out`` (and parents); a one-line error if that is impossible."""
    path = Path(out)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FlexbaseError(f"--out: cannot create {path}: {exc.strerror}") from None
    return path


@contextmanager
def locked(out: str | Path):
    """Create folder ``out`` and hold its lock while the block runs (re-entrant within one process).

    Entering removes temporary files that a killed writer left behind;
    a folder this call created is removed again if nothing was written in it.

    Yields
    ------
    Path
        The folder.

    Raises
    ------
    FlexbaseError
        ``--out: ... is being written by another flexbase process`` when
        another process holds the lock (it is not waited for), or the folder
        cannot be created or written.
    """
    created = not Path(out).exists()
    path = prepare_dir(out)
    key = path.resolve()
    if key in _held:
        yield path
        return
    try:
        fd = os.open(path / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise FlexbaseError(f"--out: cannot write in {path}: {exc.strerror}") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise FlexbaseError(f"--out: {path} is being written by another flexbase process (it holds {path / LOCK}); "
                            "allowed: wait for it to finish, or another folder") from None
    _held[key] = fd
    try:
        for stale in path.glob(TMP + "*"):
            if stale.is_dir():
                shutil.rmtree(stale)
            else:
                stale.unlink()
        yield path
    finally:
        del _held[key]
        if created and [p.name for p in path.iterdir()] == [LOCK]:  # nothing was written: leave no folder
            (path / LOCK).unlink()
            path.rmdir()
        os.close(fd)  # releases the lock


@contextmanager
def atomic(path: str | Path):
    """Yield a temporary name in ``path``'s folder (same extension); renamed to ``path`` when the block succeeds.

    The name is the writer's own (process and thread), so two writers of one file never share it: the last
    rename wins and neither fails.
    """
    path = Path(path)
    tmp = path.with_name(f"{TMP}{os.getpid()}-{threading.get_ident()}-{path.name}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


@contextmanager
def _sigint_held():
    """Hold Ctrl-C (SIGINT) back while the block runs, then raise KeyboardInterrupt if one came (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    previous = signal.signal(signal.SIGINT, lambda *_: caught.append(True))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        raise KeyboardInterrupt


def publish(folder: Path, writers: dict, replaces: tuple = ()) -> None:
    """Write a set of files into ``folder`` as one (module docstring).

    Parameters
    ----------
    folder : Path
        An existing folder (hold its :func:`locked` lock).
    writers : dict
        File name -> ``write(path)``; ``summary.json``, if among them, is renamed in last.
    replaces : sequence of str
        Earlier files of the same kind: removed unless this set writes them.
    """
    tmp = folder / f"{TMP}{os.getpid()}"
    tmp.mkdir()
    try:
        for name, write in writers.items():
            write(tmp / name)
        order = sorted(writers, key=lambda name: name == "summary.json")
        with _sigint_held():
            gone = [name for name in replaces if name not in writers]
            for name in (["summary.json"] if "summary.json" in writers else []) + gone:
                (folder / name).unlink(missing_ok=True)
            for name in order:
                os.replace(tmp / name, folder / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def write_timeseries(result, path: Path) -> None:
    """One row per control sample, header row, SI units, SPEC column order; 17 digits round-trip float64 exactly."""
    cols = result.columns()
    data = np.column_stack(list(cols.values())) if len(result.t) else np.zeros((0, len(cols)))
    np.savetxt(path, data, delimiter=",", header=",".join(cols), comments="", fmt="%.17g")


def write_summary(summary: dict, path: Path) -> None:
    """The summary object, pretty-printed JSON, written atomically."""
    with atomic(path) as tmp:
        tmp.write_text(json.dumps(summary, indent=2) + "\n")


def csv_size(scenario) -> int:
    """Estimated size of a run's ``timeseries.csv`` [bytes]: logged rows x columns x :data:`CSV_CHARS`."""
    return int(scenario.log_rows * scenario.log_columns * CSV_CHARS)


def start_warnings(scenario) -> list[str]:
    """Warnings known before a run: a residual window reaching into the path, a CSV above :data:`CSV_WARN_BYTES`."""
    from .metrics import RESIDUAL_WINDOW_S

    out = []
    if scenario.settle < RESIDUAL_WINDOW_S:
        out.append(f"settle: {scenario.settle:g} s is shorter than the {RESIDUAL_WINDOW_S:g} s window of "
                   "residual_base_deflection_m, which therefore includes the end of the path's motion")
    size = csv_size(scenario)
    if size > CSV_WARN_BYTES:
        out.append(
            f"timeseries.csv will take about {size / 2**20:.0f} MiB; [simulation] log_rate (Hz) logs fewer samples"
        )
    return out


def end_warnings(scenario, result, summary: dict) -> list[str]:
    """Warnings about a finished run: a tip error above :data:`TIP_ERROR_SHARE` of the path length, saturated
    torques."""
    out = []
    length = float(np.linalg.norm(scenario.displacement[:3]))
    tolerance = TIP_ERROR_SHARE * length
    if length > 0 and summary["max_tip_error_m"] > tolerance:
        out.append(f"max_tip_error_m: {summary['max_tip_error_m']:.4g} m is above {100 * TIP_ERROR_SHARE:g} % of the "
                   f"path length ({tolerance:.4g} m): the tip did not follow the path")
    if scenario.torque_limit is not None and len(result.t):
        saturated = np.isclose(np.abs(result.tau), scenario.torque_limit[None, :], rtol=1e-12, atol=0).any(axis=1)
        if saturated.any():
            out.append(
                f"simulation.torque_limit: the torques were at the limit on {100 * saturated.mean():.1f} % "
                "of the samples"
            )
    return out


def write_run(result, out: str | Path, plots: bool = True, scenario=None) -> dict:
    """Write a run's ``timeseries.csv``, ``summary.json`` and (optionally) ``figure.png`` into ``out`` as one set.

    Parameters
    ----------
    result : SimulationResult
    out : str or Path
        The folder, created if needed and locked while it is written
        (:func:`locked`); files of an earlier run that this one does not
        write are removed.
    plots : bool
        Write ``figure.png``.
    scenario : Scenario, optional
        The scenario that ran: adds ``settings`` (re-runnable by ``flexbase
        run OUT``) and ``warnings`` (:func:`start_warnings`, :func:`end_warnings`) to the summary.

    Returns
    -------
    dict
        The summary.
    """
    from .. import __version__

    summary = result.summary()
    summary["flexbase_version"] = __version__
    if "robot" in result.params:  # preset name or robot TOML path: lets `flexbase animate` redraw the run
        summary["robot"] = result.params["robot"]
    if scenario is not None:
        summary["settings"] = scenario.settings()
        summary["warnings"] = start_warnings(scenario) + end_warnings(scenario, result, summary)
    writers = {"timeseries.csv": lambda p: write_timeseries(result, p)}
    if plots and len(result.t) > 1:
        from .plots import run_figure

        writers["figure.png"] = lambda p: run_figure(result, p)
    writers["summary.json"] = lambda p: p.write_text(json.dumps(summary, indent=2) + "\n")
    with locked(out) as folder:
        publish(folder, writers, replaces=RUN_FILES)
    return summary


def read_summary(path: str | Path, field: str = "RESULT_DIR") -> dict:
    """A run's summary.json (a JSON object); a one-line error naming ``field`` and the file if it is not one."""
    path = Path(path)
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FlexbaseError(
            f"{field}: {path} is not valid JSON ({exc}); allowed: a summary.json written by flexbase run"
        ) from None
    if not isinstance(summary, dict):
        raise FlexbaseError(
            f"{field}: {path} holds {type(summary).__name__}, not a JSON object; allowed: a summary.json written by "
            "flexbase run"
        )
    return summary
