"""Workspace sweeps: many closed-loop runs over start positions, paths and controllers, with no lost work.

A sweep file (TOML) names a robot, the controllers, a set of start tip
positions with the rule that picks each start configuration, the paths
(directions, lengths, durations) and the success criteria::

    # first line: a description
    robot = "paper-3r"                       # preset, shipped robot or robot TOML path (relative to this file)
    controllers = ["pinv-vs", "extended-jacobian"]
    settle = 3.0                             # optional scenario keys: settle, control_rate, plant
    [start]
    x = [-0.9, 0.9, 40]                      # min, max, count [m]: a grid (points outside the
    y = [-0.9, 0.9, 40]                      #   workspace are recorded as outside) ...
    # z = [0.2, 0.6, 5]                      #   (a robot in space: x, y and z, x fastest, then y, then z)
    # points = [[0.77, 0.31], [0.6, 0.2]]    # ... or explicit points [m], each must be reachable
    rule = "nearest"                         # the start configuration nearest q_ref (below)
    q_ref = [0.0, 0.5, 0.5]                  # rad (default: the paper's; needed for any other robot)
    [path]
    directions = [[-1.0, 0.0]]               # normalised; 2 values (planar robots) or 3 (x, y, z)
    lengths = [1.0]                          # m
    durations = [9.0, 3.0]                   # s
    [success]                                # a case succeeds when it completed and stays within these
    max_tip_error_m = 1.0e-3
    peak_base_deflection_m = 0.02
    residual_base_deflection_m = 1.0e-3
    # also peak_base_vibration_m, residual_base_vibration_m: about the static equilibrium (robots under gravity)
    # [gains] and [simulation]: as in a scenario file, applied to every case

Start points and directions have the tip position's dimension: 2 for a
planar chain (task ``position-2d``), 3 for any other robot (``position-3d``;
for ``pose`` the start orientation is left free and held along the path).
The rule ``nearest``: for a planar 3R arm on a one-direction base the exact
configuration on the point's self-motion manifold nearest ``q_ref``
(:func:`flexbase.analysis.self_motion.nearest_configuration`); for any
other robot the inverse-kinematics solution within the arm's joint limits
nearest ``q_ref``, base at its static equilibrium
(:class:`flexbase.analysis.ik.TipIK`).  A point with no such configuration
is *outside the workspace*.

A *case* is one start point, path and controller.  A start point outside the
workspace, or whose whole path is not inside the reachable workspace
(:func:`flexbase.loop.simulate.check_path`: the annulus of a planar chain,
the reach ball of any other robot), is *outside* for that path: it is not
run and not counted in the shares (grey in the maps).
Every finished case is stored at once as ``OUT/cases/<case_id>.json``
(``case_id``: a hash of the case's parameters, so re-running the same sweep
into the same folder skips what is done, and a case is never stored twice);
a case that raised is stored with its error and run again next time, and so
is a case whose file cannot be read (not UTF-8 JSON, not a record: counted
in ``rerun_unreadable``).  The process running the sweep holds a case's
lock ``OUT/cases/<case_id>.lock`` (flock) from before the case is
submitted (to a local worker or a Dask cluster alike) until its record is
stored, and takes a lock only without waiting; at most
:func:`flexbase.analysis.execute.in_flight` cases are held at once.  So
two sweeps into one folder at once share the work: each skips the cases
the other holds, and once its own are stored (holding no lock) waits for
each skipped case's lock in turn and takes the stored record
(``run_by_another_process``), or runs the case itself if none was stored
(the other sweep died).  Each
record holds ``source``, the :func:`flexbase._jit.source_hash` of the code
that ran it: a case stored by other code (flexbase edited or upgraded since)
counts as not done and is run again, so one table never mixes versions; a
result from a Dask worker running other code than this machine is stored as
an error (and so run again next time).  At the
end ``OUT/table.parquet`` and ``OUT/table.csv`` (one row per case: its
parameters, ``success`` and every summary metric of SPEC section 5; lists as
JSON text) are assembled from the stored cases, with ``OUT/summary.json``
(the share of the reachable start points where each controller succeeds),
``OUT/success.png`` and ``OUT/peak_deflection.png``: one panel per
controller (columns) and per path and duration (rows); for a 3-D grid one
row per z slice too (every slice up to :data:`MAX_Z_SLICES`, else that many
evenly spaced ones from the lowest to the highest; the shares in the titles
are over the whole grid), and explicit 3-D points drawn projected along z.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .._jit import source_hash
from ..controllers import CONTROLLERS
from ..errors import FlexbaseError
from ..files import named_or_path, read_toml, shipped_files
from ..loop.scenario import scenario_from_dict
from ..loop.simulate import check_path, simulate
from ..results.io import atomic, prepare_dir, write_summary
from ..robots.model import as_float_array, load_robot, scalar
from ..robots.urdf import reach_of
from .execute import Progress, check_workers, run_tasks
from .ik import TipIK
from .self_motion import nearest_configuration

PAPER_Q = (0.0, 0.5, 0.5)
RULES = ("nearest",)
SCENARIO_KEYS = ("settle", "control_rate", "plant", "gains", "simulation")
KEYS = {
    None: ("robot", "controllers", "start", "path", "success", *SCENARIO_KEYS),
    "start": ("x", "y", "z", "points", "rule", "q_ref"),
    "path": ("directions", "lengths", "durations"),
    "success": ("max_tip_error_m", "peak_base_deflection_m", "residual_base_deflection_m", "peak_base_vibration_m",
                "residual_base_vibration_m"),
}
#: Most start points of one sweep (the shipped 40 x 40 grid has 1,600).
MAX_START_POINTS = 100_000
#: Table columns of the start point and displacement (z0, dz for a robot in space only).
COORDINATE_COLUMNS = ("x0", "y0", "z0", "dx", "dy", "dz")
#: Most z slices a map of a 3-D grid draws.
MAX_Z_SLICES = 5
#: Marker area of an explicit start point in the maps [pt^2] (grid points are drawn as cells instead).
POINT_MARKER_SIZE = 36.0
#: Summary keys written as JSON text in the table (lists and objects; Parquet cannot store an empty object).
LIST_METRICS = ("singularity_crossings_s", "vs_off_intervals_s", "base_equilibrium", "locked_joints")


@dataclass(frozen=True, eq=False)
class Sweep:
    """A validated sweep file.

    Attributes
    ----------
    name : str
    robot : str
        Preset name or robot TOML path as written; ``relative_to`` its folder.
    controllers : tuple of str
    points : ndarray, shape (P, dim)
        Start tip positions [m], dim = 2 (planar chains) or 3; ``grid`` is (nx, ny) or (nx, ny, nz) for a grid
        (x fastest), else None.
    q_ref : ndarray, shape (n,)
        Reference of the start-configuration rule [rad].
    starts : ndarray, shape (P, n)
        Each point's start configuration by the rule [rad or m]; NaN rows outside the workspace.
    displacements : ndarray, shape (D, dim)
        Path displacements [m] (direction times length).
    durations : tuple of float
        Path durations [s].
    scenario : dict
        Scenario-file keys shared by every case (settle, gains, ...).
    criteria : dict
        Upper bounds of the success criteria, metric name -> value.
    """

    name: str
    robot: str
    relative_to: str | None
    controllers: tuple
    points: np.ndarray
    grid: tuple | None
    q_ref: np.ndarray
    starts: np.ndarray
    displacements: np.ndarray
    durations: tuple
    scenario: dict
    criteria: dict


def _check_keys(table: dict, section) -> None:
    allowed = KEYS[section]
    for key in table:
        if key not in allowed:
            name = f"{section}.{key}" if section else key
            raise FlexbaseError(f"{name}: unknown key; allowed: {', '.join(allowed)}")


def _nonempty(name: str, value) -> list:
    if not isinstance(value, list) or not value:
        raise FlexbaseError(f"{name}: must be a non-empty list")
    return value


def _axis(name: str, value) -> np.ndarray:
    lo, hi, count = as_float_array(name, value, 3)
    if count != int(count) or count < 1 or hi < lo or (count == 1 and hi != lo):
        raise FlexbaseError(
            f"{name}: must be [min, max, count] with min <= max and a whole count >= 1 (count 1 needs min = max), got "
            f"{value!r}"
        )
    _bounded(name, count)
    return np.linspace(lo, hi, int(count))


def _bounded(name: str, points) -> None:
    """Raise unless a sweep has at most :data:`MAX_START_POINTS` start points."""
    if points > MAX_START_POINTS:
        raise FlexbaseError(f"{name}: {points:.0f} start points; allowed: at most {MAX_START_POINTS} "
                            "(each needs its start configuration and a closed-loop run per case)")


def _exact(robot) -> bool:
    """A planar 3R arm on a one-direction base: its start rule is the exact self-motion one."""
    return robot.planar is not None and robot.n == 3 and robot.k == 1


def _coordinates(robot) -> tuple:
    """Names of a start point's coordinates: x, y for a planar chain, else x, y, z."""
    return ("x", "y") if robot.planar is not None else ("x", "y", "z")


def _vector(name: str, value, robot) -> np.ndarray:
    """A point or direction with the tip position's dimension (see :func:`_coordinates`) [m]."""
    names = _coordinates(robot)
    v = as_float_array(name, value)
    if v.shape != (len(names),):
        raise FlexbaseError(f"{name}: must have {len(names)} values ({', '.join(names)} [m]; {robot.name} has the "
                            f"{robot.task} task), got {v.size}")
    return v


def start_configurations(robot, points, q_ref) -> np.ndarray:
    """The rule ``nearest`` at every point (P, dim) [m]: configurations (P, n) [rad or m], NaN rows outside the
    workspace (module docstring)."""
    out = np.full((len(points), robot.n), np.nan)
    ik = None if _exact(robot) else TipIK(robot)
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
    return out


def sweep_from_dict(data: dict, name: str, relative_to: str | Path | None = None) -> Sweep:
    """A validated :class:`Sweep` from a parsed sweep file (module docstring), before anything runs.

    Raises
    ------
    FlexbaseError
        For unknown or missing keys, empty grids or lists, points or
        directions of the wrong dimension for the robot, non-positive
        durations or lengths, bad controller names, scenario settings out of
        range, explicit start points out of reach or without a start
        configuration, or a grid with no start point whose path stays in the
        workspace.  The start configurations (:func:`start_configurations`)
        are found here, so a loaded sweep is checked whole.
    """
    _check_keys(data, None)
    for key in ("robot", "controllers", "start", "path"):
        if key not in data:
            raise FlexbaseError(f"{key}: required key is missing")
    for key in ("start", "path", "success"):
        if not isinstance(data.get(key, {}), dict):
            raise FlexbaseError(f"{key}: must be a table")
        _check_keys(data.get(key, {}), key)
    start, path = data["start"], data["path"]
    if not isinstance(data["robot"], str):
        raise FlexbaseError("robot: must be a preset name or a path to a robot TOML")
    robot = load_robot(data["robot"], Path(relative_to) if relative_to else None)
    axes = _coordinates(robot)
    controllers = tuple(dict.fromkeys(_nonempty("controllers", data["controllers"])))  # a repeated name runs once
    for c in controllers:
        if not isinstance(c, str) or c not in CONTROLLERS:
            raise FlexbaseError(f"controllers: unknown {c!r}; allowed: {', '.join(CONTROLLERS)}")
    if "z" in start and len(axes) == 2:
        raise FlexbaseError(f"start.z: {robot.name} is planar, its start points have 2 coordinates; allowed: x, y")
    if "points" in start:
        if any(key in start for key in axes):
            raise FlexbaseError(f"start: give either points or the grid {', '.join(axes)}, not both")
        _bounded("start.points", len(_nonempty("start.points", start["points"])))
        points = np.array([_vector(f"start.points[{i}]", p, robot) for i, p in enumerate(start["points"])])
        grid = None
    else:
        for key in axes:
            if key not in start:
                raise FlexbaseError(f"start.{key}: required key is missing (or give start.points)")
        values = [_axis(f"start.{key}", start[key]) for key in axes]
        _bounded(", ".join(f"start.{key}" for key in axes), np.prod([len(v) for v in values]))
        points = np.stack(np.meshgrid(*values[::-1], indexing="ij")[::-1], axis=-1).reshape(-1, len(axes))
        grid = tuple(len(v) for v in values)
    rule = start.get("rule", "nearest")
    if rule not in RULES:
        raise FlexbaseError(f"start.rule: unknown {rule!r}; allowed: {', '.join(RULES)}")
    if "q_ref" not in start and not _exact(robot):
        raise FlexbaseError(f"start.q_ref: required key is missing; allowed: {robot.n} joint values [rad or m] of "
                            f"{robot.name} (the default is the paper's, for a planar 3R arm)")
    q_ref = as_float_array("start.q_ref", start.get("q_ref", list(PAPER_Q)), robot.n)
    for key in ("directions", "lengths", "durations"):
        if key not in path:
            raise FlexbaseError(f"path.{key}: required key is missing")
    given = _nonempty("path.directions", path["directions"])
    directions = [_vector(f"path.directions[{i}]", d, robot) for i, d in enumerate(given)]
    if any(np.linalg.norm(d) == 0 for d in directions):
        raise FlexbaseError("path.directions: a direction has zero length")
    lengths = as_float_array("path.lengths", _nonempty("path.lengths", path["lengths"]))
    durations = as_float_array("path.durations", _nonempty("path.durations", path["durations"]))
    for label, values in (("path.lengths", lengths), ("path.durations", durations)):
        if np.any(values <= 0):
            raise FlexbaseError(f"{label}: must be > 0, got {values.tolist()}")
    displacements = np.array([length * d / np.linalg.norm(d) for d in directions for length in lengths])
    criteria = {}
    for key, value in data.get("success", {}).items():
        bound = scalar(f"success.{key}", value)
        if bound <= 0:
            raise FlexbaseError(f"success.{key}: must be > 0, got {bound}")
        criteria[key] = bound
    sweep = Sweep(
        name=name,
        robot=data["robot"],
        relative_to=None if relative_to is None else str(relative_to),
        controllers=controllers,
        points=points,
        grid=grid,
        q_ref=q_ref,
        starts=np.full((len(points), robot.n), np.nan),
        displacements=displacements,
        durations=tuple(float(d) for d in durations),
        scenario={k: data[k] for k in SCENARIO_KEYS if k in data},
        criteria=criteria,
    )
    for c in controllers:  # every scenario setting, controller and duration checked once, before any case runs
        for T in sweep.durations:
            _scenario(sweep, c, q_ref, displacements[0], T)
    on_path = _paths_inside(sweep)
    if grid is None and not on_path.all():
        i, j = np.argwhere(~on_path)[0]
        raise FlexbaseError(f"start.points[{j}]: the path {displacements[i].tolist()} m from {points[j].tolist()} m "
                            f"leaves the reachable workspace of {robot.name}")
    used = on_path.any(axis=0)  # the start rule runs where some path stays inside
    sweep.starts[used] = start_configurations(robot, points[used], q_ref)
    if grid is None and np.isnan(sweep.starts).any():
        j = int(np.flatnonzero(np.isnan(sweep.starts[:, 0]))[0])
        raise FlexbaseError(f"start.points[{j}]: no configuration within the joint limits puts the tip at "
                            f"{points[j].tolist()} m: it is outside the workspace of {robot.name}")
    inside = reachable(sweep)
    if not inside.any():
        raise FlexbaseError(f"start: no grid point has its whole path inside the reachable workspace of {robot.name}")
    return sweep


def _layout(sweep: Sweep, controller: str, q0, displacement, duration) -> dict:
    """The scenario-file layout (SPEC section 6) of one case."""
    return {"robot": sweep.robot, "controller": controller, **sweep.scenario,
            "initial": {"q": [float(v) for v in q0]},
            "path": {"type": "line", "displacement": [float(v) for v in displacement], "duration": float(duration)}}


def _scenario(sweep: Sweep, controller, q0, displacement, duration):
    return scenario_from_dict(_layout(sweep, controller, q0, displacement, duration), sweep.name,
                              Path(sweep.relative_to) if sweep.relative_to else None)


def reachable(sweep: Sweep) -> np.ndarray:
    """(D, P) bool: start point p has its start configuration and the path of displacement d from it stays inside
    the workspace."""
    return _paths_inside(sweep) & ~np.isnan(sweep.starts[:, 0])[None, :]


def _paths_inside(sweep: Sweep) -> np.ndarray:
    """(D, P) bool: the path of displacement d from start point p stays inside the reach
    (:func:`flexbase.loop.simulate.check_path`)."""
    base = _scenario(sweep, sweep.controllers[0], sweep.q_ref, sweep.displacements[0], sweep.durations[0])
    out = np.zeros((len(sweep.displacements), len(sweep.points)), dtype=bool)
    for i, d in enumerate(sweep.displacements):
        s = base.replace(displacement=d)
        for j, p in enumerate(sweep.points):
            try:
                check_path(s, p)
                out[i, j] = True
            except FlexbaseError:
                pass
    return out


def load_sweep(spec: str | Path) -> Sweep:
    """A sweep by shipped name (:func:`builtin_sweeps`, e.g. ``paper-3r-workspace``) or TOML path."""
    path = named_or_path(spec, "sweep", "sweeps")
    return sweep_from_dict(read_toml(path, "sweep"), path.stem, path.parent)


def builtin_sweeps() -> dict[str, Path]:
    """Shipped sweep files by name."""
    return shipped_files("sweeps")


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
    axes = _axes(sweep)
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
                    layout = _layout(sweep, c, sweep.starts[j], d, T)
                    key = json.dumps({"start": list(start.values()), "layout": layout}, sort_keys=True)
                    case_id = hashlib.sha1(key.encode()).hexdigest()[:16]
                    cases[case_id] = {"case_id": case_id, "controller": c, **start,
                                      **{f"d{a}": float(v) for a, v in zip(axes, d)}, "duration": float(T),
                                      "q0": layout["initial"]["q"], "layout": layout, "relative_to": sweep.relative_to,
                                      "name": sweep.name}
    return cases


def _axes(sweep: Sweep) -> tuple:
    """The coordinate names of the sweep's points: x, y (planar) or x, y, z."""
    return ("x", "y", "z")[: sweep.points.shape[1]]


def run_case(case: dict) -> dict:
    """Simulate one case (no plots, no time series), on a local worker or a Dask worker.

    Returns
    -------
    dict
        ``case_id``, ``summary`` (SPEC section 5, or None), ``error``
        (None, or the one-line error of a case that raised) and ``source``
        (:func:`flexbase._jit.source_hash` of the code that ran it).
    """
    record = {"case_id": case["case_id"], "summary": None, "error": None, "source": source_hash()}
    try:
        scenario = scenario_from_dict(
            case["layout"], case["name"], Path(case["relative_to"]) if case["relative_to"] else None
        )
        record["summary"] = simulate(scenario).summary()
    except Exception as exc:  # recorded with the case; the sweep goes on
        record["error"] = f"{type(exc).__name__}: {exc}".splitlines()[0]
    return record


def _lock(folder: Path, case_id: str, wait: bool) -> int | None:
    """Take ``folder/<case_id>.lock`` (flock): the open file that holds it (close it to release), or None if
    another process holds it (``wait=False``)."""
    fd = os.open(folder / f"{case_id}.lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
    except BlockingIOError:
        os.close(fd)
        return None
    except BaseException:
        os.close(fd)
        raise
    return fd


def _claimed(folder: Path, todo: dict, records: dict, locks: dict, held: dict):
    """Yield ``(case_id, case)`` for each case of ``todo`` this process takes, holding its lock.

    Each case's lock ``folder/<case_id>.lock`` is tried without waiting
    when the case is drawn (:func:`flexbase.analysis.execute.run_tasks`
    draws the next case as a worker frees up).  A case whose lock this
    process gets and that no other process stored meanwhile (see
    :func:`_fresh`; ``records``: the records read before the run) is
    yielded, its open lock file put in ``locks`` (case_id -> file
    descriptor) for the caller to close once the case's record is stored.
    Every other case (another process holds or stored it) goes to
    ``held`` (case_id -> case), its lock released at once.
    """
    for case_id, case in todo.items():
        fd = _lock(folder, case_id, wait=False)
        if fd is not None and _fresh(folder, case_id, records) is None:
            locks[case_id] = fd
            yield case_id, case
            continue
        if fd is not None:
            os.close(fd)
        held[case_id] = case


def _fresh(folder: Path, case_id: str, records: dict) -> dict | None:
    """The record of ``case_id`` stored since ``records`` (case_id -> record) were read, by another process, or
    None (a record equal to the one read before, such as the same error again, counts as not stored)."""
    kind, record = read_record(folder, case_id)
    return record if kind == "stored" and record != records.get(case_id) else None


def _store(folder: Path, record: dict) -> None:
    """Write a case record atomically (a reader never sees half a file)."""
    with atomic(folder / f"{record['case_id']}.json") as tmp:
        tmp.write_text(json.dumps(record) + "\n")


def read_record(folder: Path, case_id: str) -> tuple[str, dict | None]:
    """A stored case record and what it is.

    Returns
    -------
    kind : str
        ``missing``; ``unreadable`` (not UTF-8 JSON, not an object with
        this ``case_id`` and either a ``summary`` or an ``error``);
        ``other-source`` (stored by other flexbase code, see
        :func:`flexbase._jit.source_hash`, or without ``source``); or ``stored``.
    record : dict or None
        The record when ``kind`` is ``stored``.
    """
    try:
        record = json.loads((folder / f"{case_id}.json").read_text(encoding="utf-8"))
    except FileNotFoundError:
        return "missing", None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return "unreadable", None
    if not (
        isinstance(record, dict)
        and record.get("case_id") == case_id
        and (
            isinstance(record.get("summary"), dict)
            and "completed" in record["summary"]
            and record.get("error") is None
            or record.get("summary", 0) is None
            and isinstance(record.get("error"), str)
        )
    ):
        return "unreadable", None
    return ("stored", record) if record.get("source") == source_hash() else ("other-source", None)


def stored_records(folder: Path, cases: dict) -> tuple[dict[str, dict], dict[str, int]]:
    """The stored records of ``cases`` made by this code (case_id -> record), and how many files were of each other
    kind.

    Missing and unreadable files, and records of other code (see
    :func:`read_record`), count as not stored.
    """
    out, kinds = {}, {"unreadable": 0, "other-source": 0}
    for case_id in cases:
        kind, record = read_record(folder, case_id)
        if kind == "stored":
            out[case_id] = record
        elif kind != "missing":
            kinds[kind] += 1
    return out, kinds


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


def _group(frame: pd.DataFrame, controller: str, displacement, duration) -> pd.DataFrame:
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
                group = _group(frame, c, d, T)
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


def _categories(sweep, frame, inside, i, T, c):
    """Per start point: 0 outside, 1 succeeded, 2 completed but missed a criterion, 3 diverged, 4 error or not run."""
    group = _group(frame, c, sweep.displacements[i], T)
    starts = zip(*(group[f"{a}0"] for a in _axes(sweep)))
    by_point = {start: row for start, row in zip(starts, group.itertuples())}
    cat = np.where(inside[i], 4, 0)
    peak = np.full(len(sweep.points), np.nan)
    for j, p in enumerate(sweep.points):
        row = by_point.get(tuple(float(v) for v in p))
        if row is None or row.error:
            continue
        cat[j] = 1 if row.success else (2 if row.completed else 3)
        peak[j] = row.peak_base_deflection_m
    return cat, peak


def _slices(sweep: Sweep) -> list:
    """The z values [m] a map draws a row of panels for: None (every point, projected along z) unless a 3-D grid."""
    if sweep.grid is None or len(sweep.grid) == 2:
        return [None]
    zs = np.unique(sweep.points[:, 2])
    picked = np.unique(np.linspace(0, len(zs) - 1, min(len(zs), MAX_Z_SLICES)).round().astype(int))
    return [float(zs[j]) for j in picked]


def _map_figures(sweep: Sweep, frame: pd.DataFrame, inside: np.ndarray, share_list: list[dict], out: Path) -> None:
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap, LogNorm

    robot = load_robot(sweep.robot, Path(sweep.relative_to) if sweep.relative_to else None)
    centre, inner, outer = reach_of(robot)
    slices = _slices(sweep)
    combos = [(i, T, z) for i in range(len(sweep.displacements)) for T in sweep.durations for z in slices]
    ncol, nrow = len(sweep.controllers), len(combos)
    box = None  # explicit points: the axes fit them
    if sweep.grid is not None:  # the grid's x-y box and half a step beyond: marker squares one step wide
        lo, hi = sweep.points[:, :2].min(axis=0), sweep.points[:, :2].max(axis=0)
        steps = [(b - a) / (count - 1) for a, b, count in zip(lo, hi, sweep.grid) if count > 1]
        step = min(steps) if steps else 0.05
        box = (lo - step / 2, hi + step / 2)
        cells = float(np.max(box[1] - box[0])) / step
    share_of = {(s["controller"], tuple(s["displacement_m"]), s["duration_s"]): s for s in share_list}
    colors = ListedColormap(["0.88", "tab:green", "tab:orange", "tab:red", "k"])
    labels = ["outside the workspace", "succeeded", "missed a criterion", "diverged", "error"]
    peaks = frame.loc[frame.error == "", "peak_base_deflection_m"].to_numpy(dtype=float) * 1e3
    positive = peaks[peaks > 0]
    norm = (
        LogNorm(vmin=positive.min(), vmax=positive.max()) if positive.size else LogNorm(1.0, 10.0)
    )  # no run: any scale
    for kind in ("success", "peak_deflection"):
        fig, axes = plt.subplots(nrow, ncol, figsize=(4.6 * ncol, 4.4 * nrow), constrained_layout=True, squeeze=False)
        if sweep.grid is None:  # explicit points: markers of one size, whatever their spacing
            marker, size = "o", POINT_MARKER_SIZE
        else:  # a grid: a square cell per point [pt^2]
            marker, size = "s", (4.6 * 72 * 0.7 / cells) ** 2
        for r, (i, T, z) in enumerate(combos):
            at = np.ones(len(sweep.points), bool) if z is None else np.isclose(sweep.points[:, 2], z)
            for col, c in enumerate(sweep.controllers):
                ax = axes[r, col]
                cat, peak = (a[at] for a in _categories(sweep, frame, inside, i, T, c))
                x, y = sweep.points[at, 0], sweep.points[at, 1]
                if kind == "success":
                    ax.scatter(x, y, c=cat, cmap=colors, vmin=-0.5, vmax=4.5, marker=marker, s=size, lw=0)
                else:
                    ax.scatter(x[cat == 0], y[cat == 0], c="0.88", marker=marker, s=size, lw=0)
                    ok = np.isfinite(peak)
                    mesh = ax.scatter(
                        x[ok], y[ok], c=peak[ok] * 1e3, norm=norm, cmap="viridis", marker=marker, s=size, lw=0
                    )
                    ax.scatter(x[cat == 3], y[cat == 3], c="r", marker="x", s=size / 3, lw=1)
                height = 0.0 if z is None else z - centre[2]  # the reach's circle in this slice
                for rad in (inner, outer):
                    if rad > abs(height) and np.isfinite(rad):
                        circle = plt.Circle(centre[:2], np.sqrt(rad**2 - height**2), fill=False, color="k", lw=1)
                        ax.add_patch(circle)
                d = sweep.displacements[i]
                s = share_of[(c, tuple(d.tolist()), T)]
                where = "" if sweep.points.shape[1] == 2 else (", all z" if z is None else f", z = {z:g} m")
                if box is not None:
                    ax.set(xlim=(box[0][0], box[1][0]), ylim=(box[0][1], box[1][1]))
                ax.set(
                    xlabel="start x [m]",
                    ylabel="start y [m]",
                    aspect="equal",
                    title=f"{c}, T = {T:g} s, d = ({', '.join(f'{v:g}' for v in d)}) m{where}\nsucceeds on "
                          f"{100 * s['share']:.1f}% of {s['reachable_start_points']} reachable starts",
                )
        if kind == "success":
            handles = [plt.Line2D([], [], marker=marker, ls="", color=colors(k), ms=10) for k in range(5)]
            fig.legend(handles, labels, loc="outside lower center", ncol=5 if ncol > 1 else 2)
        else:
            fig.colorbar(mesh, ax=axes, shrink=0.6, label="peak base deflection [mm] (same scale in every panel)")
            axes[0, 0].scatter([], [], c="r", marker="x", label="diverged")
            axes[0, 0].legend(loc="lower left", fontsize=8)
        fig.suptitle(
            f"sweep {sweep.name} ({sweep.robot}):\n"
            + ("success over the start positions" if kind == "success" else "peak base deflection")
        )
        with atomic(out / f"{kind}.png") as tmp:
            fig.savefig(tmp, dpi=100)
        plt.close(fig)


def run_sweep(sweep: Sweep, out, workers: int | None = None, scheduler: str | None = None, progress: bool = True,
              plots: bool = True) -> dict:
    """Run every case not yet stored under ``out``, then write the table, summary and maps.

    Parameters
    ----------
    sweep : Sweep
    out : str or Path
        Output folder; ``out/cases`` holds one record per finished case.
    workers : int, optional
        Local worker processes (default: all cores).
    scheduler : str, optional
        ``dask.distributed`` scheduler address; the cases run on that cluster.
    progress : bool
        Write a progress line (cases done, failed, estimated time left) to stderr.
    plots : bool
        Write ``success.png`` and ``peak_deflection.png``.

    Returns
    -------
    dict
        What ``summary.json`` holds: counts and the success shares.
    """
    check_workers(workers)
    root = prepare_dir(out)
    folder = prepare_dir(root / "cases")
    inside = reachable(sweep)
    cases = plan(sweep, inside)
    records, kinds = stored_records(folder, cases)
    done = {k for k, r in records.items() if r["error"] is None}
    todo = {k: c for k, c in cases.items() if k not in done}
    run_now, by_another = len(todo), 0
    here = source_hash()
    bar = Progress(f"sweep {sweep.name}", len(todo)) if progress and todo else None
    while todo:
        locks, held = {}, {}
        try:
            for case_id, record, lost in run_tasks(
                run_case, _claimed(folder, todo, records, locks, held), workers, scheduler
            ):
                if lost is not None:
                    record = {"case_id": case_id, "summary": None, "error": lost, "source": here}
                elif record["source"] != here:
                    record = {"case_id": case_id, "summary": None, "source": here,
                              "error": f"the worker ran flexbase source {record['source']}, this machine has {here}"}
                _store(folder, record)
                os.close(locks.pop(case_id))
                records[case_id] = record
                if bar:
                    bar.update(record["error"] is not None)
        finally:
            for fd in locks.values():
                os.close(fd)
        todo = {}
        for case_id, case in held.items():  # this process holds no lock now: wait for each other one's, one at a time
            fd = _lock(folder, case_id, wait=True)
            try:
                record = _fresh(folder, case_id, records)
            finally:
                os.close(fd)
            if record is None:  # that process failed or died before storing it: run it here
                todo[case_id] = case
                continue
            records[case_id] = record
            by_another += 1
            if bar:
                bar.update(record["error"] is not None)
    frame = table(cases, records, sweep.criteria)
    for name, write in (("table.parquet", frame.to_parquet), ("table.csv", frame.to_csv)):
        with atomic(root / name) as tmp:
            write(tmp, index=False)
    share_list = shares(sweep, frame, inside)
    totals = {}
    for s in share_list:
        t = totals.setdefault(s["controller"], [0, 0])
        t[0] += s["succeeded"]
        t[1] += s["reachable_start_points"]
    summary = {
        "sweep": sweep.name,
        "robot": sweep.robot,
        "controllers": list(sweep.controllers),
        "start_points": len(sweep.points),
        "cases": len(cases),
        "run_now": run_now - by_another,
        "run_by_another_process": by_another,
        "skipped_already_stored": len(done),
        "rerun_stored_by_other_source": kinds["other-source"],
        "rerun_unreadable": kinds["unreadable"],
        "source": here,
        "errors": int((frame.error != "").sum()),
        "criteria": {"completed": True, **sweep.criteria},
        "share_by_controller": {c: ok / n for c, (ok, n) in totals.items()},
        "shares": share_list,
    }
    write_summary(summary, root / "summary.json")
    if plots:
        _map_figures(sweep, frame, inside, share_list, root)
    return summary
