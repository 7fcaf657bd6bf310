"""The measured log ``flexbase identify`` reads: a CSV with the ``timeseries.csv`` names, checked for a robot.

The columns it reads are declared once, in :func:`log_columns`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import FlexbaseError
from ...loop.log import log_columns as timeseries_columns
from ...results.io import increasing, numbers, read_csv
from ...robots.model import Robot


def log_columns(robot: Robot) -> tuple[dict[str, tuple[str, int, bool]], set[str]]:
    """The columns of a log of ``robot`` (the ``timeseries.csv`` names, SPEC section 5): the one place that knows them.

    Returns
    -------
    measured : dict
        Prefix -> (size name, size, required): the columns ``PREFIX_1..PREFIX_size`` identification reads.
    ignored : set of str
        The robot's other ``timeseries.csv`` columns (computed, not measured; :func:`flexbase.loop.log.log_columns`,
        every logged signal's): accepted and not used.
    """
    k, n = ("k", robot.k), ("n", robot.n)
    measured = {"xi": (*k, True), "vb": (*k, False), "ab": (*k, False), "q": (*n, True), "dq": (*n, True),
                "tau": (*n, False)}
    ignored = {c for c, signal, _ in timeseries_columns(robot.k, robot.n, robot.m) if signal not in measured} - {"t"}
    return measured, ignored


@dataclass(frozen=True, eq=False)
class MeasuredLog:
    """The measured columns of a log.  Time-first arrays, SI units.

    Attributes
    ----------
    t : (N,) time [s], evenly spaced
    xi : (N, k) base deflection [m or rad]
    q, dq : (N, n) joint angles [rad] and velocities [rad/s]
    vb, ab : (N, k) or None
        Measured base velocity and acceleration, when logged (``ab`` is not used: module docstring).
    tau : (N, n) or None
        Joint torques [N m] (read, not needed by the base rows).
    source : str
        Where the log came from (for messages and the written robot file).
    """

    t: np.ndarray
    xi: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    vb: np.ndarray | None = None
    ab: np.ndarray | None = None
    tau: np.ndarray | None = None
    source: str = "log"

    @property
    def dt(self) -> float:
        """Sample interval [s]."""
        return float(self.t[1] - self.t[0])


def read_log(path, robot: Robot) -> MeasuredLog:
    """Read and check a CSV log (header row; the timeseries.csv names) for ``robot``.

    Raises
    ------
    FlexbaseError
        For a missing, unreadable or not regular file, unknown or missing columns, columns
        that do not match the robot's k and n, text or NaN values, and time
        that does not increase evenly.
    """
    return log_from_columns(read_csv(path, "LOG"), robot, str(path))


def log_from_columns(columns: dict, robot: Robot, source: str = "log") -> MeasuredLog:
    """A :class:`MeasuredLog` from named columns (name -> (N,) array), checked as :func:`read_log` says."""
    measured, ignored = log_columns(robot)
    groups = {p: {} for p in measured}
    if "t" not in columns:
        raise FlexbaseError(f"LOG: required column 't' is missing in {source}")
    for name in columns:
        m = re.match(rf"^({'|'.join(measured)})_([1-9][0-9]*)$", name)
        if m:
            groups[m.group(1)][int(m.group(2))] = name
        elif name != "t" and name not in ignored:
            raise FlexbaseError(
                f"LOG: unknown column {name!r}; allowed: t, xi_i, vb_i, ab_i (i = 1..k), q_j, dq_j, tau_j "
                "(j = 1..n) and the other timeseries.csv columns"
            )
    arrays = {}
    for prefix, (size, want, required) in measured.items():
        got = sorted(groups[prefix])
        if not got and not required:
            continue
        if got != list(range(1, want + 1)):
            have = ", ".join(groups[prefix][i] for i in got) or "none"
            raise FlexbaseError(f"LOG: columns {prefix}_*: the robot {Path(robot.name).name} has {size} = {want} "
                                f"({prefix}_1..{prefix}_{want}), the log has {have}")
        arrays[prefix] = np.column_stack([numbers(columns[groups[prefix][i]], groups[prefix][i], "LOG") for i in got])
    t = numbers(columns["t"], "t", "LOG")
    if t.size < 2:
        raise FlexbaseError(f"LOG: {source} has {t.size} rows; allowed: at least 2")
    increasing(t, "LOG")
    step = np.diff(t)
    if np.max(np.abs(step - step.mean())) > 1e-6 * step.mean():
        raise FlexbaseError(
            f"t: the samples must be evenly spaced (the filter assumes it); steps from {step.min():.6g} "
            f"to {step.max():.6g} s"
        )
    return MeasuredLog(t=t, source=source, **arrays)
