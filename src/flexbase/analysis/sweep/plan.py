"""Planning a sweep: the start configurations, which paths stay in the workspace, and the cases."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ...errors import FlexbaseError
from ...loop.scenario import scenario_from_dict
from ...loop.setup import check_path
from ...progress import Progress
from ..ik import TipIK
from ..self_motion import nearest_configuration

if TYPE_CHECKING:
    from .file import Sweep

#: Start points from which the set-up (paths in the workspace, start configurations) shows its progress.
SETUP_PROGRESS_POINTS = 500


def exact_rule(robot) -> bool:
    """A planar 3R arm on a one-direction base: its start rule is the exact self-motion one."""
    return robot.planar is not None and robot.n == 3 and robot.k == 1


def _progress(label: str, total: int, show: bool, counted: str) -> Progress | None:
    """A set-up stage's progress line (stderr) when ``show`` and there are :data:`SETUP_PROGRESS_POINTS` or more."""
    return Progress(label, total, counted=counted) if show and total >= SETUP_PROGRESS_POINTS else None


def start_configurations(robot, points, q_ref, progress: str | None = None) -> np.ndarray:
    """The rule ``nearest`` at every point (P, dim) [m]: configurations (P, n) [rad or m], NaN rows outside the
    workspace (:mod:`flexbase.analysis.sweep`).  ``progress``: the label of a progress line on stderr (many points
    only, :data:`SETUP_PROGRESS_POINTS`)."""
    out = np.full((len(points), robot.n), np.nan)
    ik = None if exact_rule(robot) else TipIK(robot)
    bar = _progress(f"{progress}: start configurations", len(points), progress is not None, "outside")
    for j, p in enumerate(points):
        if ik is not None:
            q = ik.solve(p, q_ref)
        else:
            try:
                q = nearest_configuration(robot, p, q_ref)
            except FlexbaseError:  # outside the workspace
                q = None
        if q is not None:
            out[j] = q
        if bar:
            bar.update(q is None)
    return out


def case_layout(sweep: Sweep, controller: str, q0, displacement, duration) -> dict:
    """The scenario-file layout (SPEC section 6) of one case."""
    return {"robot": sweep.robot, "controller": controller, **sweep.scenario,
            "initial": {"q": [float(v) for v in q0]},
            "path": {"type": "line", "displacement": [float(v) for v in displacement], "duration": float(duration)}}


def case_scenario(sweep: Sweep, controller, q0, displacement, duration):
    """The :class:`~flexbase.loop.scenario.Scenario` of one case (:func:`case_layout`)."""
    return scenario_from_dict(case_layout(sweep, controller, q0, displacement, duration), sweep.name,
                              Path(sweep.relative_to) if sweep.relative_to else None)


def reachable(sweep: Sweep) -> np.ndarray:
    """(D, P) bool: start point p has its start configuration and the path of displacement d from it stays inside
    the workspace (found once, when the sweep was loaded)."""
    return sweep.inside


def paths_inside(sweep: Sweep, progress: str | None = None) -> np.ndarray:
    """(D, P) bool: the path of displacement d from start point p stays inside the reach
    (:func:`flexbase.loop.setup.check_path`).  ``progress`` as for :func:`start_configurations`."""
    base = case_scenario(sweep, sweep.controllers[0], sweep.q_ref, sweep.displacements[0], sweep.durations[0])
    out = np.zeros((len(sweep.displacements), len(sweep.points)), dtype=bool)
    bar = _progress(f"{progress}: paths in the workspace", out.size, progress is not None, "outside")
    for i, d in enumerate(sweep.displacements):
        s = base.replace(displacement=d)
        for j, p in enumerate(sweep.points):
            try:
                check_path(s, p)
                out[i, j] = True
            except FlexbaseError:
                pass
            if bar:
                bar.update(not out[i, j])
    return out


def plan(sweep: Sweep, inside: np.ndarray) -> dict[str, dict]:
    """Every case of the sweep, case_id -> case, in a fixed order (start point, path, duration, controller).

    A case holds its parameters (``controller``, ``x0``, ``y0`` and for a
    robot in space ``z0`` [m], ``dx``, ``dy`` (``dz``) [m], ``duration`` [s],
    ``q0`` [rad]) and the scenario
    layout it runs.  ``case_id`` hashes the layout (robot, controller,
    start configuration, path and every scenario setting) and the start
    point, so it does not depend on the order or on the rest of the sweep.
    ``inside`` is :func:`reachable`'s answer.
    """
    axes = axes_of(sweep)
    cases = {}
    for j, p in enumerate(sweep.points):
        if not inside[:, j].any():
            continue
        start = {f"{a}0": float(v) for a, v in zip(axes, p)}
        for i, d in enumerate(sweep.displacements):
            if not inside[i, j]:
                continue
            for T in sweep.durations:
                for c in sweep.controllers:
                    layout = case_layout(sweep, c, sweep.starts[j], d, T)
                    key = json.dumps({"start": list(start.values()), "layout": layout}, sort_keys=True)
                    case_id = hashlib.sha1(key.encode()).hexdigest()[:16]
                    cases[case_id] = {"case_id": case_id, "controller": c, **start,
                                      **{f"d{a}": float(v) for a, v in zip(axes, d)}, "duration": float(T),
                                      "q0": layout["initial"]["q"], "layout": layout, "relative_to": sweep.relative_to,
                                      "name": sweep.name}
    return cases


def axes_of(sweep: Sweep) -> tuple:
    """The coordinate names of the sweep's points: x, y (planar) or x, y, z."""
    return ("x", "y", "z")[: sweep.points.shape[1]]

