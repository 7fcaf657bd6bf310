"""Results on disk: ``timeseries.csv`` and ``summary.json`` exactly as SPEC section 5 says, written so nothing is
half-written.

A run folder is written as one set (:func:`flexbase.results.store.publish`)
while its lock is held (:func:`flexbase.results.store.locked`): a folder
with a ``summary.json`` always holds one complete set, and a second writer
is refused with a one-line error naming the folder.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..errors import FlexbaseError
from .store import atomic as atomic  # re-exported: writers of one file import it from here too
from .store import locked, publish

#: The files of a ``flexbase run`` folder: each run writes a subset and removes the rest.
RUN_FILES = ("timeseries.csv", "figure.png", "summary.json")
#: A share of the path length: a larger max tip error is warned about.
TIP_ERROR_SHARE = 0.01
#: timeseries.csv sizes above this are warned about before the run [bytes].
CSV_WARN_BYTES = 100 * 2**20
#: Characters per CSV value (17 significant digits, sign, exponent, comma), for the size estimate.
CSV_CHARS = 24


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
    from ..loop.paths import path_length

    out = []
    length = path_length(result.info.path_type, result.info.path, result.info.path_start)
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
