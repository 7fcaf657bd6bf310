"""Results on disk: ``timeseries.csv`` and ``summary.json`` exactly as SPEC section 5 says, written so nothing is
half-written.

A run folder is written as one set (:func:`flexbase.results.store.publish`)
while its lock is held (:func:`flexbase.results.store.locked`): a folder
with a ``summary.json`` always holds one complete set, and a second writer
is refused with a one-line error naming the folder.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from ..errors import FlexbaseError
from ..files import read_input
from .store import atomic as atomic  # re-exported: writers of one file import it from here too
from .store import conforms, locked, publish

#: The files of a ``flexbase run`` folder: each run writes a subset and removes the rest.
RUN_FILES = ("timeseries.csv", "figure.png", "summary.json")
#: A share of the path length: a larger max tip error is warned about.
TIP_ERROR_SHARE = 0.01
#: timeseries.csv sizes above this are warned about before the run [bytes].
CSV_WARN_BYTES = 100 * 2**20
#: Characters per CSV value (17 significant digits, sign, exponent, comma), for the size estimate.
CSV_CHARS = 24
#: Largest magnitude of a value read from a CSV (a run's ``timeseries.csv``, a measured log; SI units): far beyond
#: any run or measurement, and small enough that identification's products of up to four values (its covariance),
#: with the filter's 1 / dt^2 and summed over the rows, stay finite in double precision.
MAX_ABS = 1e30


def write_timeseries(result, path: Path) -> None:
    """One row per control sample, header row, SI units, SPEC column order; 17 digits round-trip float64 exactly."""
    cols = result.columns()
    data = np.column_stack(list(cols.values())) if len(result.t) else np.zeros((0, len(cols)))
    np.savetxt(path, data, delimiter=",", header=",".join(cols), comments="", fmt="%.17g")


def csv_size(scenario) -> int:
    """Estimated size of a run's ``timeseries.csv`` [bytes]: logged rows x columns x :data:`CSV_CHARS`."""
    return int(scenario.log_rows * scenario.log_columns * CSV_CHARS)


def start_warnings(scenario) -> list[str]:
    """Warnings known before a run: a residual window reaching into the path, a CSV above :data:`CSV_WARN_BYTES`."""
    from ..loop.metrics import RESIDUAL_WINDOW_S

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
    """Warnings about a finished run: a tip error above :data:`TIP_ERROR_SHARE` of the path length, vibration
    suppression that was off for most of the run (a controller that switches it), saturated torques, joints
    outside their position or speed limits."""
    from ..controllers import get_controller
    from ..loop.paths import path_length

    out = []
    length = path_length(result.info.plan, min(result.info.m, 3))
    tolerance = TIP_ERROR_SHARE * length
    if length > 0 and summary["max_tip_error_m"] > tolerance:
        out.append(f"max_tip_error_m: {summary['max_tip_error_m']:.4g} m is above {100 * TIP_ERROR_SHARE:g} % of the "
                   f"path length ({tolerance:.4g} m): the tip did not follow the path")
    if get_controller(scenario.controller).switches_vs and len(result.t):
        on = float(np.mean(result.vs_active > 0))
        rule = "gains.vs_cutoff" if scenario.vs_cutoff > 0 else "gains.b_b_threshold"
        if on == 0.0:
            out.append(f"{rule}: vibration suppression never switched on (the self-motion's coupling to the base "
                       "stayed below the switching rule's bound): the run is pinv's")
        elif on < 0.5:
            out.append(f"{rule}: vibration suppression was off for {100 * (1 - on):.0f} % of the run")
    tau_max = result.info.limits.tau_max
    if np.isfinite(tau_max).any() and len(result.t):
        saturated = np.isclose(np.abs(result.tau), tau_max[None, :], rtol=1e-12, atol=0).any(axis=1)
        if saturated.any():
            field = "simulation.torque_limit" if scenario.torque_limit is not None else "limits.torque"
            out.append(f"{field}: the torques were at the limit on {100 * saturated.mean():.1f} % of the samples")
    for kind, field in (("position_violations", "limits.position"), ("velocity_violations", "limits.velocity")):
        outside = {joint: s for joint, s in summary["joint_limits"][kind].items() if s > 0}
        if outside:
            what = "outside its position limits" if kind == "position_violations" else "above its speed limit"
            out.append(f"{field}: " + ", ".join(f"{joint} {what} for {s:.3g} s" for joint, s in outside.items()))
    return out


def write_run(result, out: str | Path, plots: bool = True, scenario=None) -> dict:
    """Write a run's ``timeseries.csv``, ``summary.json`` and (optionally) ``figure.png`` into ``out`` as one set.

    Parameters
    ----------
    result : SimulationResult
    out : str or Path
        The folder, created if needed and locked while it is written
        (:func:`flexbase.results.store.locked`); files of an earlier run that this one does not
        write are removed.
    plots : bool
        Write ``figure.png``.
    scenario : Scenario, optional
        The scenario that ran: adds ``settings`` (re-runnable by ``flexbase
        run OUT``, with every gain that ran: ``g_b`` and the gain rule's too)
        and ``warnings`` (:func:`start_warnings`, :func:`end_warnings`) to the summary.

    Returns
    -------
    dict
        The summary.
    """
    from .. import __version__

    summary = result.summary()
    summary["flexbase_version"] = __version__
    summary["robot"] = result.info.robot  # preset name or robot TOML path: lets `flexbase animate` redraw the run
    if scenario is not None:  # every gain that ran, the rule's included: `flexbase run OUT` runs it again exactly
        summary["settings"] = scenario.settings(result.info.settings_gains)
        summary["warnings"] = start_warnings(scenario) + end_warnings(scenario, result, summary)
    writers = {"timeseries.csv": lambda p: write_timeseries(result, p)}
    if plots and len(result.t) > 1:
        from .plots import run_figure

        writers["figure.png"] = lambda p: run_figure(result, p)
    writers["summary.json"] = lambda p: p.write_text(json.dumps(summary, indent=2) + "\n")
    with locked(out) as folder:
        publish(folder, writers, replaces=RUN_FILES)
    return summary


def is_summary(summary) -> bool:
    """Whether ``summary`` is one that :func:`flexbase.loop.metrics.summarize` makes: its keys, each value of its
    kind (:data:`flexbase.loop.metrics.SUMMARY_KINDS`); a stored case's check
    (:class:`flexbase.results.store.RecordStore`)."""
    from ..loop.metrics import SUMMARY_KINDS

    return conforms(summary, SUMMARY_KINDS)


def read_csv(path: str | Path, field: str) -> dict[str, np.ndarray]:
    """The columns of a CSV file with a header row (``timeseries.csv``'s layout), by name, as read (not yet numbers:
    :func:`numbers` checks a column).

    Raises
    ------
    FlexbaseError
        Naming ``field``: a missing or unreadable file, one that is not a regular file (a folder; a pipe, which
        would wait for a writer; a device such as /dev/zero, which never ends), or not a CSV table (empty, a row
        with more values than the header).
    """
    import pandas as pd

    data = read_input(Path(path), field, "CSV", max_bytes=None)
    try:
        frame = pd.read_csv(io.BytesIO(data))
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise FlexbaseError(f"{field}: {path} is not a CSV table: {str(exc).strip().splitlines()[0]}") from None
    return {str(c).strip(): frame[c].to_numpy() for c in frame.columns}


def numbers(values, name: str, field: str) -> np.ndarray:
    """A column (N,) as finite floats of magnitude at most :data:`MAX_ABS`, or a one-line error naming ``field``,
    the column and its first bad row (row 1 = the first data row; an empty value is what a truncated file leaves)."""
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        bad = next(i for i, v in enumerate(values) if not _is_number(v))
        raise FlexbaseError(f"{field}: column {name}, data row {bad + 1}: {values[bad]!r} is not a number") from None
    if not np.all(np.isfinite(arr)):
        bad = int(np.argmax(~np.isfinite(arr)))
        raise FlexbaseError(
            f"{field}: column {name}, data row {bad + 1}: {arr[bad]} (empty or not finite); allowed: finite numbers"
        )
    if np.any(np.abs(arr) > MAX_ABS):
        bad = int(np.argmax(np.abs(arr) > MAX_ABS))
        raise FlexbaseError(f"{field}: column {name}, data row {bad + 1}: {arr[bad]:.6g} is out of range; allowed: "
                            f"finite numbers of magnitude at most {MAX_ABS:g} (SI units)")
    return arr


def increasing(t: np.ndarray, field: str) -> None:
    """Check that the times ``t`` (N,) [s] of a table's rows increase; a one-line error naming ``field`` and the first
    row that does not."""
    step = np.diff(t)
    if np.any(step <= 0):
        i = int(np.argmax(step <= 0)) + 1
        raise FlexbaseError(f"{field}: column t: must increase from row to row; data row {i + 1} has t = {t[i]:.9g} s "
                            f"after t = {t[i - 1]:.9g} s")


def _is_number(value) -> bool:
    try:
        float(value)
        return True
    except (TypeError, ValueError):
        return False
