"""The sweep's table (one row per case) and its success shares."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from ...loop.metrics import SUMMARY_KINDS

if TYPE_CHECKING:
    from .file import Sweep

#: Table columns of the start point and displacement (z0, dz for a robot in space only).
COORDINATE_COLUMNS = ("x0", "y0", "z0", "dx", "dy", "dz")
#: Summary keys written as JSON text in the table: every kind but a scalar's (lists and objects; Parquet cannot
#: store an empty object), from their declarations (:data:`flexbase.loop.metrics.SUMMARY_KINDS`).
LIST_METRICS = tuple(k for k, kind in SUMMARY_KINDS.items()
                     if kind not in ("string", "bool", "number", "number or null"))


def succeeded(summary: dict | None, criteria: dict) -> bool:
    """Completed, and every criterion's metric within its bound."""
    return bool(summary and summary["completed"] and all(summary[k] <= v for k, v in criteria.items()))


def table(cases: dict, records: dict, criteria: dict) -> pd.DataFrame:
    """One row per case, in plan order: parameters, ``success``, ``error`` and the SPEC section 5 metrics."""
    rows = []
    for case_id, case in cases.items():
        record = records.get(case_id)
        if record is None:
            continue
        summary = dict(record["summary"] or {})
        for key in LIST_METRICS:
            if key in summary:
                summary[key] = json.dumps(summary[key])
        row = {k: case[k] for k in ("case_id", "controller", *COORDINATE_COLUMNS, "duration") if k in case}
        row.update({f"q0_{j + 1}": v for j, v in enumerate(case["q0"])})
        row["success"] = succeeded(record["summary"], criteria)
        row["error"] = record["error"] or ""
        row.update({k: v for k, v in summary.items() if k != "controller"})
        rows.append(row)
    frame = pd.DataFrame(rows)
    for key in (
        "completed",
        "peak_base_deflection_m",
        *criteria,
    ):  # read by the shares and maps: NaN if no case has a summary
        if key not in frame:
            frame[key] = np.nan
    return frame


def rows_of(frame: pd.DataFrame, controller: str, displacement, duration) -> pd.DataFrame:
    """The rows of one controller, displacement and duration."""
    rows = (frame.controller == controller) & (frame.duration == duration)
    for a, v in zip("xyz", displacement):
        rows &= np.isclose(frame[f"d{a}"], v)
    return frame[rows]


def shares(sweep: Sweep, frame: pd.DataFrame, inside: np.ndarray) -> list[dict]:
    """Per controller, path and duration: reachable start points (``inside`` from :func:`reachable`), successes,
    share."""
    out = []
    for i, d in enumerate(sweep.displacements):
        for T in sweep.durations:
            for c in sweep.controllers:
                group = rows_of(frame, c, d, T)
                n_in = int(inside[i].sum())
                ok = int(group.success.sum())
                completed = group[group.completed == True]  # noqa: E712 (NaN for errors)
                out.append(
                    {
                        "controller": c,
                        "displacement_m": d.tolist(),
                        "duration_s": T,
                        "reachable_start_points": n_in,
                        "succeeded": ok,
                        "completed": len(completed),
                        "errors": int((group.error != "").sum()),
                        "completed_but_above": {k: int((completed[k] > v).sum()) for k, v in sweep.criteria.items()},
                        "share": ok / n_in,
                    }
                )
    return out

