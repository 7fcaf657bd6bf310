"""Reading a sweep file (the format: :mod:`flexbase.analysis.sweep`): every key checked, the start
configurations found, before anything runs."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...controllers import controllers as known_controllers
from ...errors import FlexbaseError
from ...files import named_or_path, read_toml, shipped_files
from ...loop.scenario import memory_budget
from ...robots.schema import load_robot
from ...values import MAX_MAGNITUDE, as_float_array, choice, scalar
from .plan import case_scenario, exact_rule, paths_inside, start_configurations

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
#: Most cases of one sweep: start points x paths x durations x controllers (each case is planned in memory).
MAX_CASES = 1_000_000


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
    inside : ndarray of bool, shape (D, P)
        Start point p has its start configuration and the path of displacement d from it stays inside the workspace
        (:func:`flexbase.analysis.sweep.reachable`).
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
    inside: np.ndarray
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


def _coordinates(robot) -> tuple:
    """Names of a start point's coordinates: x, y for a planar chain, else x, y, z."""
    return ("x", "y") if robot.planar is not None else ("x", "y", "z")


def _vector(name: str, value, robot, limit: float | None = MAX_MAGNITUDE) -> np.ndarray:
    """A point [m] or (``limit=None``: of any size) a direction with the tip position's dimension
    (:func:`_coordinates`)."""
    names = _coordinates(robot)
    v = as_float_array(name, value, limit=limit)
    if v.shape != (len(names),):
        raise FlexbaseError(f"{name}: must have {len(names)} values ({', '.join(names)} [m]; {robot.name} has the "
                            f"{robot.task} task), got {v.size}")
    return v


def _unit(name: str, direction: np.ndarray) -> np.ndarray:
    """``direction`` scaled to length 1 (scaled by its largest component first: 1e308 does not overflow)."""
    top = np.max(np.abs(direction))
    if top == 0:
        raise FlexbaseError(f"{name}: has zero length; allowed: a direction with a non-zero component")
    scaled = direction / top
    return scaled / np.linalg.norm(scaled)


def _check_memory(T: float, scenario) -> None:
    """Raise, naming ``path.durations``, if one case of duration ``T`` exceeds a run's memory budget
    (:meth:`flexbase.loop.scenario.Scenario.check_memory`, the default budget): every such case would fail."""
    need, budget = scenario.memory_estimate(), memory_budget()
    if need > budget:
        raise FlexbaseError(
            f"path.durations: a case of T = {T:g} s (settle {scenario.settle:g} s) needs about {need / 2**30:.3g} GiB "
            f"({scenario.steps + 1} control samples, {scenario.log_rows} logged), above a run's budget of "
            f"{budget / 2**30:.3g} GiB; allowed: shorter durations or settle, a lower control_rate or "
            "[simulation] log_rate"
        )


def sweep_from_dict(data: dict, name: str, relative_to: str | Path | None = None, progress: bool = False) -> Sweep:
    """A validated :class:`Sweep` from a parsed sweep file (:mod:`flexbase.analysis.sweep`), before anything runs.

    ``progress``: show the set-up's progress on stderr (many start points only,
    :data:`flexbase.analysis.sweep.plan.SETUP_PROGRESS_POINTS`).

    Raises
    ------
    FlexbaseError
        For unknown or missing keys, empty grids or lists, points or
        directions of the wrong dimension for the robot, non-positive
        durations or lengths, bad controller names, scenario settings out of
        range, explicit start points out of reach or without a start
        configuration, or a grid with no start point whose path stays in the
        workspace, or durations whose cases would exceed a run's memory
        budget.  The start configurations
        (:func:`flexbase.analysis.sweep.start_configurations`) are found here,
        so a loaded sweep is checked whole.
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
    robot = load_robot(data["robot"], Path(relative_to) if relative_to else None)
    axes = _coordinates(robot)
    controllers = tuple(  # a repeated name runs once
        dict.fromkeys(choice("controllers", c, known_controllers()) for c in _nonempty("controllers",
                                                                                      data["controllers"]))
    )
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
    if "q_ref" not in start and not exact_rule(robot):
        raise FlexbaseError(f"start.q_ref: required key is missing; allowed: {robot.n} joint values [rad or m] of "
                            f"{robot.name} (the default is the paper's, for a planar 3R arm)")
    q_ref = as_float_array("start.q_ref", start.get("q_ref", list(PAPER_Q)), robot.n)
    for key in ("directions", "lengths", "durations"):
        if key not in path:
            raise FlexbaseError(f"path.{key}: required key is missing")
    given = _nonempty("path.directions", path["directions"])
    directions = [_unit(f"path.directions[{i}]", _vector(f"path.directions[{i}]", d, robot, limit=None))
                  for i, d in enumerate(given)]
    lengths = as_float_array("path.lengths", _nonempty("path.lengths", path["lengths"]))
    durations = as_float_array("path.durations", _nonempty("path.durations", path["durations"]))
    for label, values in (("path.lengths", lengths), ("path.durations", durations)):
        if np.any(values <= 0):
            raise FlexbaseError(f"{label}: must be > 0, got {values.tolist()}")
    displacements = np.array([length * d for d in directions for length in lengths])
    cases = len(points) * len(displacements) * len(durations) * len(controllers)
    if cases > MAX_CASES:
        raise FlexbaseError(f"path: {cases} cases ({len(points)} start points x {len(displacements)} paths x "
                            f"{len(durations)} durations x {len(controllers)} controllers); allowed: at most "
                            f"{MAX_CASES}")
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
        inside=np.zeros((len(displacements), len(points)), dtype=bool),
        displacements=displacements,
        durations=tuple(float(d) for d in durations),
        scenario={k: data[k] for k in SCENARIO_KEYS if k in data},
        criteria=criteria,
    )
    for T in sweep.durations:  # every scenario setting, controller and duration checked once, before any case runs
        for c in controllers:
            scenario = case_scenario(sweep, c, q_ref, displacements[0], T)
        _check_memory(T, scenario)
    label = f"sweep {name}" if progress else None
    on_path = paths_inside(sweep, label)
    if grid is None and not on_path.all():
        i, j = np.argwhere(~on_path)[0]
        raise FlexbaseError(f"start.points[{j}]: the path {displacements[i].tolist()} m from {points[j].tolist()} m "
                            f"leaves the reachable workspace of {robot.name}")
    used = on_path.any(axis=0)  # the start rule runs where some path stays inside
    sweep.starts[used] = start_configurations(robot, points[used], q_ref, label)
    if grid is None and np.isnan(sweep.starts).any():
        j = int(np.flatnonzero(np.isnan(sweep.starts[:, 0]))[0])
        raise FlexbaseError(f"start.points[{j}]: no configuration within the joint limits puts the tip at "
                            f"{points[j].tolist()} m: it is outside the workspace of {robot.name}")
    sweep.inside[:] = on_path & ~np.isnan(sweep.starts[:, 0])[None, :]
    if not sweep.inside.any():
        raise FlexbaseError(f"start: no grid point has its whole path inside the reachable workspace of {robot.name}")
    return sweep


def load_sweep(spec: str | Path, progress: bool = False) -> Sweep:
    """A sweep by shipped name (:func:`builtin_sweeps`, e.g. ``paper-3r-workspace``) or TOML path; ``progress`` as
    for :func:`sweep_from_dict`."""
    path = named_or_path(spec, "sweep", "sweeps")
    return sweep_from_dict(read_toml(path, "sweep"), path.stem, path.parent, progress)


def builtin_sweeps() -> dict[str, Path]:
    """Shipped sweep files by name."""
    return shipped_files("sweeps")

