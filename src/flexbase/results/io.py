"""Results on disk: ``timeseries.csv`` and ``summary.json`` exactly as SPEC section 5 says."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..errors import FlexbaseError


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


def write_timeseries(result, path: Path) -> None:
    """One row per control sample, header row, SI units, SPEC column order; 17 digits round-trip float64 exactly."""
    cols = result.columns()
    data = np.column_stack(list(cols.values())) if len(result.t) else np.zeros((0, len(cols)))
    np.savetxt(path, data, delimiter=",", header=",".join(cols), comments="", fmt="%.17g")


def write_summary(summary: dict, path: Path) -> None:
    """The summary object, pretty-printed JSON."""
    path.write_text(json.dumps(summary, indent=2) + "\n")


def write_run(result, out: str | Path, plots: bool = True) -> dict:
    """Write a run's ``timeseries.csv``, ``summary.json`` and (optionally) ``figure.png`` into ``out``.

    Returns
    -------
    dict
        The summary.
    """
    path = prepare_dir(out)
    summary = result.summary()
    if "robot" in result.params:  # preset name or robot TOML path: lets `flexbase animate` redraw the run
        summary["robot"] = result.params["robot"]
    write_timeseries(result, path / "timeseries.csv")
    write_summary(summary, path / "summary.json")
    if plots and len(result.t) > 1:
        from .plots import run_figure

        run_figure(result, path / "figure.png")
    return summary


def read_summary(path: str | Path) -> dict:
    """A run's summary.json; a one-line error if it is not a JSON object."""
    try:
        summary = json.loads(Path(path).read_text())
    except (ValueError, UnicodeDecodeError) as exc:
        raise FlexbaseError(f"RESULT_DIR: {path} is not valid JSON ({exc}); allowed: a summary.json written by flexbase run") from None
    if not isinstance(summary, dict):
        raise FlexbaseError(f"RESULT_DIR: {path} holds a JSON {type(summary).__name__}, not an object; "
                            "allowed: a summary.json written by flexbase run")
    return summary
