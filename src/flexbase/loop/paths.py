"""Path types: what a scenario's ``[path]`` table may ask the tip to do, each declared once (SPEC sections 6, 8).

A :class:`PathType` says everything the rest of flexbase needs of one
``type``: its own ``[path]`` keys and their checks, and its reference as a
:class:`~flexbase.controllers.trajectory.Plan` (a piecewise quintic of time
built with scipy's interpolators, C2, from the tip's start at rest to its
end at rest).  From the plan come the compiled reference the loop tracks
(shaped or warped by the controllers that do so,
:mod:`flexbase.controllers.trajectory`), the points of the geometric path
(the reach check, the path length), the tip's distance from it
(``max_path_error_m``) and when the reference reaches its end
(``path_end_time_s``), unless the type says otherwise.  Adding a path type is
one entry of :data:`PATH_TYPES`.

A key whose name is a :class:`~flexbase.loop.scenario.Scenario` field
(``displacement``, ``duration``) is held there; the others in ``Scenario.path_keys``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..controllers.trajectory import Plan, at_rest, hold_plan, line_plan, plan_of
from ..errors import FlexbaseError
from ..values import as_float_array, scalar

#: How far the tip's start may be from where a path says it starts (a trajectory's first point, a circle's
#: plane) [m].
START_TOLERANCE = 1e-3
#: Points per piece of a plan where its geometric path is sampled (the reach check, the path length, the
#: distance from the path).
SAMPLES_PER_PIECE = 20


@dataclass(frozen=True)
class PathType:
    """One ``[path] type``.

    Attributes
    ----------
    name : str
        The ``type`` value.
    description : str
        One line.
    keys : dict
        Its own ``[path]`` keys (``type`` is every type's): key -> ``check(value, robot) -> value`` (a one-line
        FlexbaseError naming ``path.KEY``).  Every key is required but those in ``optional``.
    plan : callable
        ``plan(values, p0, shaper=None) -> Plan``: the reference from the tip's start ``p0`` (m,) [m (, rad)];
        ``values`` the type's keys by name.  ``shaper``, the impulses ``(times (J,) [s], amplitudes (J,))`` of
        an input-shaping controller (:mod:`flexbase.controllers.input_shaping`), which convolves the whole plan
        with them: a type whose points must be passed plans for it (``waypoints``); the others ignore it.  A
        one-line FlexbaseError where the values do not fit the start (a trajectory's first point off it).
    optional : tuple of str
        Keys that may be left out (their check receives None).
    check : callable, optional
        ``check(values, robot)``: the checks between keys (a one-line FlexbaseError naming one).
    duration : callable, optional
        ``duration(values) -> float``: the time of the path's last point [s], for a type without the key
        ``duration`` (``waypoints``: the last of ``times``).
    files : tuple of str
        Keys that name files, relative to the scenario file's folder (made absolute when it is read).
    waypoints : callable, optional
        ``waypoints(values) -> (key, points (N, c) [m], times (N,) [s])``: points the tip must pass at given
        times, the key that holds them: each checked against the reach (named ``path.KEY[i]`` when outside) and
        measured (summary ``waypoint_errors_m``, :func:`waypoint_errors`).
    path_error : callable, optional
        ``path_error(tip, values, p0) -> (N,)``: distance of the tip positions ``tip`` (N, c) from the geometric
        path [m], whatever the timing (``max_path_error_m``); default: from the plan's curve
        (:func:`plan_distance`).
    end_time : callable, optional
        ``end_time(t, tip_des, values, plan) -> float or None``: when the reference reaches its end [s]
        (``path_end_time_s``), from the logged desired tip (N, m); default: the first sample from which it stays
        at the plan's end point (None if never).
    """

    name: str
    description: str
    keys: dict[str, Callable]
    plan: Callable
    optional: tuple[str, ...] = ()
    check: Callable | None = None
    duration: Callable | None = None
    files: tuple[str, ...] = ()
    waypoints: Callable | None = None
    path_error: Callable | None = None
    end_time: Callable | None = None


def plan_times(plan: Plan) -> np.ndarray:
    """Times [s] along a plan where its geometric path is sampled: :data:`SAMPLES_PER_PIECE` per moving piece."""
    if len(plan.breaks) == 1:
        return plan.breaks.copy()
    s = np.linspace(0.0, 1.0, SAMPLES_PER_PIECE, endpoint=False)
    b = plan.breaks
    return np.concatenate([(b[:-1, None] + s[None, :] * np.diff(b)[:, None]).ravel(), b[-1:]])


def path_points(plan: Plan, c: int) -> np.ndarray:
    """Points (S, c) along the plan's geometric path (its first ``c`` components), in order [m]."""
    return plan(plan_times(plan))[:, :c]


def plan_distance(x: np.ndarray, plan: Plan) -> np.ndarray:
    """Distance (N,) [m] of the points ``x`` (N, c) from the geometric path of ``plan`` (its first c components).

    The nearest of the plan's sampled points (:func:`plan_times`; a KD-tree, scipy), then the nearest point of
    the curve between the samples beside it, by a golden-section search in time (60 steps: the bracket shrinks
    to 3e-13 of the samples' interval): the distance to the curve itself, not to a polyline through its samples.
    """
    from scipy.spatial import cKDTree

    c = x.shape[1]
    ts = plan_times(plan)
    pts = plan(ts)[:, :c]
    dist, i = cKDTree(pts).query(x)
    if len(ts) == 1:
        return dist
    lo, hi = ts[np.maximum(i - 1, 0)], ts[np.minimum(i + 1, len(ts) - 1)]
    off = lambda t: np.linalg.norm(plan(t)[:, :c] - x, axis=1)  # noqa: E731
    g = (np.sqrt(5.0) - 1.0) / 2.0
    for _ in range(60):
        t1, t2 = hi - g * (hi - lo), lo + g * (hi - lo)
        f1, f2 = off(t1), off(t2)
        hi, lo = np.where(f1 < f2, t2, hi), np.where(f1 < f2, lo, t1)
    return np.minimum(dist, np.minimum(f1, f2))


def settled_at_end(t: np.ndarray, tip_des: np.ndarray, end: np.ndarray) -> float | None:
    """The first time of ``t`` (N,) from which the desired tip ``tip_des`` (N, m) stays at ``end`` (m,) to 1e-12
    relative (None if it is not there at the last sample)."""
    if len(t) == 0:
        return None
    off = np.linalg.norm(tip_des - end, axis=1) > 1e-12 * (1.0 + np.abs(tip_des).max())
    if off[-1]:
        return None
    moved = np.flatnonzero(off)
    return float(t[moved[-1] + 1]) if moved.size else float(t[0])


def _duration(value, robot) -> float:
    T = scalar("path.duration", value)
    if T <= 0:
        raise FlexbaseError(f"path.duration: must be > 0, got {T}")
    return T


# --- line -------------------------------------------------------------------------------------------------


def line_displacement(value, robot) -> np.ndarray:
    """``path.displacement`` (m,) of ``robot`` checked; the pose task takes 3 values (orientation held) or 6.

    For the pose task the last three values are a rotation vector Phi [rad]
    (world frame, |Phi| < pi): the desired orientation is
    ``R_d = exp3(sigma Phi) R0`` along the path, R0 the start orientation.
    """
    if robot.m != 6:
        return as_float_array("path.displacement", value, robot.m)
    d = as_float_array("path.displacement", value)
    if d.shape == (3,):
        d = np.concatenate([d, np.zeros(3)])
    if d.shape != (6,):
        raise FlexbaseError(
            f"path.displacement: the pose task takes 3 values (m) or 6 (m, then a rotation vector in rad), got {d.size}"
        )
    _short_rotation("path.displacement", "the rotation vector (values 4 to 6)", d[3:])
    return d


def _short_rotation(field: str, what: str, psi) -> None:
    if np.linalg.norm(psi) >= np.pi:
        raise FlexbaseError(f"{field}: {what} must be shorter than pi rad, got {np.linalg.norm(psi):.4g}")


def _line_error(tip, values, p0) -> np.ndarray:
    """Distance to the segment from ``p0`` along ``displacement`` (its first c components; without translation: the
    distance from its start)."""
    d = values["displacement"]
    c = tip.shape[1]
    rel, dp = tip - p0[:c], d[:c]
    s = np.clip(rel @ dp / (dp @ dp), 0.0, 1.0) if dp @ dp > 0 else np.zeros(len(rel))
    return np.linalg.norm(rel - s[:, None] * dp, axis=1)


# --- waypoints --------------------------------------------------------------------------------------------


def _points(value, robot) -> np.ndarray:
    c = min(robot.m, 3)
    pts = as_float_array("path.points", value)
    if pts.ndim != 2 or pts.shape[1] != c or len(pts) == 0:
        raise FlexbaseError(f"path.points: must be a list of points of {c} values each [m] (task {robot.task}), got "
                            f"shape {pts.shape}")
    return pts


def _times(value, robot) -> np.ndarray:
    times = as_float_array("path.times", value)
    if times.ndim != 1 or len(times) == 0:
        raise FlexbaseError(f"path.times: must be a list of times [s], one per point, got shape {times.shape}")
    steps = np.diff(np.concatenate([[0.0], times]))
    if np.any(steps <= 0):
        i = int(np.flatnonzero(steps <= 0)[0])
        before = "0 (the start)" if i == 0 else f"times[{i - 1}] = {times[i - 1]:g} s"
        raise FlexbaseError(f"path.times: must increase from 0 (the start), got times[{i}] = {times[i]:g} s after "
                            f"{before}")
    return times


def _orientations(value, robot):
    if value is None:
        return None
    if robot.m != 6:
        raise FlexbaseError(f"path.orientations: only for the pose task (task = \"pose\"); this robot's task is "
                            f"{robot.task}")
    psi = as_float_array("path.orientations", value)
    if psi.ndim != 2 or psi.shape[1] != 3:
        raise FlexbaseError(f"path.orientations: must be a list of rotation vectors of 3 values each [rad], got "
                            f"shape {psi.shape}")
    for i, row in enumerate(psi):
        _short_rotation(f"path.orientations[{i}]", "a rotation vector", row)
    return psi


def _waypoints_check(values, robot) -> None:
    n, nt = len(values["points"]), len(values["times"])
    if nt != n:
        raise FlexbaseError(f"path.times: one time per point, got {nt} times for {n} points")
    if values.get("orientations") is not None and len(values["orientations"]) != n:
        raise FlexbaseError(f"path.orientations: one per point, got {len(values['orientations'])} for {n} points")


def _waypoint_targets(values, p0) -> np.ndarray:
    """The waypoints (N, m): the points, then (pose task) their orientations (default: the start's, held)."""
    pts = values["points"]
    if len(p0) != 6:
        return pts
    psi = values.get("orientations")
    return np.hstack([pts, np.zeros((len(pts), 3)) if psi is None else psi])


def _waypoints_plan(values, p0, shaper=None) -> Plan:
    """The degree-5 spline through the start (t = 0) and the waypoints at their times, at rest at both ends.

    With a ``shaper`` (impulses t_j, A_j; mean delay delta = sum_j A_j t_j) the spline's values y_i at the
    inner waypoints are solved so that the shaped reference sum_j A_j s(t - t_j) passes waypoint i at
    t_i + delta (the spline is linear in its values: one linear solve per coordinate); it rests at the last.
    """
    from scipy.interpolate import make_interp_spline

    w = _waypoint_targets(values, p0)
    knots = np.concatenate([[0.0], values["times"]])
    Y = np.vstack([p0, w])
    if shaper is not None and len(w) > 1:
        times, amps = (np.asarray(a, dtype=float) for a in shaper)
        basis = make_interp_spline(knots, np.eye(len(knots)), k=5, bc_type=at_rest(len(knots)))
        at = np.clip(knots[1:-1, None] + amps @ times - times[None, :], 0.0, knots[-1])  # (N - 1, J)
        G = np.einsum("j,ijl->il", amps, basis(at))  # (N - 1, N + 1): shaped value at t_i + delta per unit y_l
        inner = G[:, 1:-1]
        rhs = w[:-1] - G[:, :1] @ p0[None, :] - G[:, -1:] @ w[-1:]
        if np.linalg.cond(inner) > 1e8:
            raise FlexbaseError(
                "path.times: the waypoints are too close in time for the controller's input shaping (its impulses "
                f"span {times[-1]:.3g} s) to pass each of them; allowed: waypoints further apart in time, or a "
                "controller without input shaping")
        Y[1:-1] = np.linalg.solve(inner, rhs)
    return plan_of(make_interp_spline(knots, Y, k=5, bc_type=at_rest(Y.shape[1])), end=w[-1])


# --- hold -------------------------------------------------------------------------------------------------


def _hold_end(t, tip_des, values, plan):
    """The hold's end: its duration, once the run got there."""
    T = values["duration"]
    return T if len(t) and t[-1] >= T - 1e-9 else None


# --- circle -----------------------------------------------------------------------------------------------


def _center(value, robot) -> np.ndarray:
    return as_float_array("path.center", value, min(robot.m, 3))


def _normal(value, robot):
    if value is None:
        if robot.m != 2:
            raise FlexbaseError(f"path.normal: required key is missing (path type circle, task {robot.task})")
        return np.array([0.0, 0.0, 1.0])
    n = as_float_array("path.normal", value, 3)
    if np.linalg.norm(n) == 0:
        raise FlexbaseError("path.normal: must not be zero")
    n = n / np.linalg.norm(n)
    if robot.m == 2 and abs(n[2]) < 1 - 1e-12:
        raise FlexbaseError(f"path.normal: a planar task's circle turns about z; allowed: [0, 0, 1] or [0, 0, -1], "
                            f"got {np.asarray(value).tolist()}")
    return n


def _angle(value, robot) -> float:
    angle = scalar("path.angle", value)
    if angle == 0:
        raise FlexbaseError("path.angle: must not be 0 (the angle swept, rad, either sign)")
    return angle


def _circle_frame(values, p0):
    """The circle's centre in the start's plane a (3,), its radius vector u = p0 - a (3,) and the normal n (3,)."""
    c3, p3 = np.zeros(3), np.zeros(3)
    c3[: len(values["center"])] = values["center"]
    p3[: min(len(p0), 3)] = p0[:3]
    n = values["normal"]
    off = float((p3 - c3) @ n)
    if abs(off) > START_TOLERANCE:
        raise FlexbaseError(f"path.center: the tip's start is {abs(off) * 1e3:.2f} mm off the circle's plane (through "
                            f"center, normal to normal); allowed: at most {START_TOLERANCE * 1e3:g} mm")
    a = c3 + off * n
    u = p3 - a
    if np.linalg.norm(u) <= START_TOLERANCE:
        raise FlexbaseError(f"path.center: the tip's start is {np.linalg.norm(u) * 1e3:.2f} mm from the circle's "
                            f"axis; allowed: a radius above {START_TOLERANCE * 1e3:g} mm (the start is on the circle)")
    return a, u, n


#: A circle's plan is a quintic Hermite interpolation of the exact arc: pieces per radian swept at the peak speed
#: of the quintic timing, and at least :data:`MIN_CIRCLE_PIECES` (the timing's own curvature): the position is
#: within 1e-10 of the radius of the arc's, the acceleration within 1e-7 m/s^2 (tests/loop/test_paths.py).
PIECES_PER_RADIAN = 20.0 * 1.875
MIN_CIRCLE_PIECES = 64


def _circle_plan(values, p0, shaper=None) -> Plan:
    """The arc from the start about the axis through ``center`` along ``normal`` by ``angle`` (right-hand rule),
    quintic rest-to-rest in ``duration``: p = a + cos(theta) u + sin(theta) (n x u), theta = angle sigma(t/T),
    interpolated by a quintic Hermite (scipy ``BPoly.from_derivatives``) through its exact p, v, a."""
    from scipy.interpolate import BPoly

    a, u, n = _circle_frame(values, p0)
    w = np.cross(n, u)
    angle, T = values["angle"], values["duration"]
    pieces = max(MIN_CIRCLE_PIECES, int(np.ceil(PIECES_PER_RADIAN * abs(angle))))
    t = np.linspace(0.0, T, pieces + 1)
    s = t / T
    th = angle * (10 * s**3 - 15 * s**4 + 6 * s**5)
    dth = angle * (30 * s**2 - 60 * s**3 + 30 * s**4) / T
    ddth = angle * (60 * s - 180 * s**2 + 120 * s**3) / T**2
    cos, sin = np.cos(th)[:, None], np.sin(th)[:, None]
    p = a + cos * u + sin * w
    dp = dth[:, None] * (-sin * u + cos * w)
    ddp = ddth[:, None] * (-sin * u + cos * w) - (dth**2)[:, None] * (cos * u + sin * w)
    c = min(len(p0), 3)
    m = len(p0)
    Y = np.zeros((pieces + 1, 3, m))
    Y[:, 0, :c], Y[:, 1, :c], Y[:, 2, :c] = p[:, :c], dp[:, :c], ddp[:, :c]
    Y[0, 0] = p0  # the start exactly (the rotation part of the pose task stays 0: orientation held)
    end = Y[-1, 0].copy()
    return plan_of(BPoly.from_derivatives(t, Y), end=end)


def _circle_error(tip, values, p0) -> np.ndarray:
    """Distance (N,) of the tip (N, c) from the arc: from the circle where the tip's angle about the axis is within
    the arc's, else from the nearer end."""
    a, u, n = _circle_frame(values, p0)
    R = np.linalg.norm(u)
    e1, e2 = u / R, np.cross(n, u) / R
    x = np.zeros((len(tip), 3))
    x[:, : tip.shape[1]] = tip
    d = x - a
    h, x1, x2 = d @ n, d @ e1, d @ e2
    to_circle = np.hypot(np.hypot(x1, x2) - R, h)
    angle = values["angle"]
    if abs(angle) >= 2 * np.pi:
        return to_circle
    phi = np.mod(np.arctan2(x2, x1) * np.sign(angle), 2 * np.pi)  # measured in the arc's direction
    ends = np.stack([a + u, a + np.cos(angle) * u + np.sin(angle) * R * e2])
    to_ends = np.linalg.norm(x[:, None, :] - ends[None], axis=2).min(axis=1)
    return np.where(phi <= abs(angle), to_circle, to_ends)


# --- trajectory -------------------------------------------------------------------------------------------


def trajectory_columns(m: int) -> list[str]:
    """The position columns of a trajectory file of a task of dimension ``m``: p_x, p_y[, p_z][, r_x, r_y, r_z]."""
    return ["p_x", "p_y", "p_z"][: min(m, 3)] + (["r_x", "r_y", "r_z"] if m == 6 else [])


def _rate_columns(m: int, prefix: str) -> list[str]:
    """The ``prefix`` (``v`` or ``a``) columns: v_x, v_y[, v_z][, v_rx, v_ry, v_rz]."""
    return [f"{prefix}_{c[2:] if c.startswith('p_') else c.replace('_', '')}" for c in trajectory_columns(m)]


def read_trajectory(path, m: int):
    """A trajectory file checked: times (N,) [s], positions (N, m) and, when the file has them, velocities and
    accelerations (N, m) each (else None).

    Raises
    ------
    FlexbaseError
        Naming ``path.file``: a missing or unreadable file, other columns, a value that is not a finite number
        (its line and column), times that do not start at 0 or do not increase, fewer than 2 rows, a last row
        not at rest.
    """
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise FlexbaseError(f"path.file: no such file: {path}")
    try:
        frame = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise FlexbaseError(f"path.file: {path.name} is not a CSV table ({str(exc).splitlines()[0]})") from None
    cols, rates = trajectory_columns(m), _rate_columns(m, "v") + _rate_columns(m, "a")
    have = list(frame.columns)
    if have[:1] != ["t"] or not set(cols) <= set(have) or not set(have) <= {"t", *cols, *rates} or (
            set(have) & set(rates) and not set(rates) <= set(have)):
        raise FlexbaseError(f"path.file: {path.name} has the columns {', '.join(have)}; allowed: t, "
                            f"{', '.join(cols)} and optionally all of {', '.join(rates)} (task of {m} values)")
    values = np.empty((len(frame), len(have)))
    for j, col in enumerate(have):
        for i, text in enumerate(frame[col]):
            try:
                values[i, j] = float(text)
            except ValueError:
                values[i, j] = np.nan
            if not np.isfinite(values[i, j]):
                raise FlexbaseError(f"path.file: {path.name} line {i + 2}, column {col}: must be a finite number, got "
                                    f"{text!r}")
    if len(values) < 2:
        raise FlexbaseError(f"path.file: {path.name} has {len(values)} rows; allowed: at least 2")
    t = values[:, 0]
    if abs(t[0]) > 1e-12:
        raise FlexbaseError(f"path.file: {path.name} line 2: t must start at 0, got {t[0]:g} s")
    back = np.flatnonzero(np.diff(t) <= 0)
    if back.size:
        i = int(back[0]) + 1
        raise FlexbaseError(f"path.file: {path.name} line {i + 2}: t must increase, got {t[i]:g} s after "
                            f"{t[i - 1]:g} s")
    column = {c: values[:, have.index(c)] for c in have}
    p = np.stack([column[c] for c in cols], axis=1)
    if not set(rates) <= set(have):
        return t, p, None, None
    v = np.stack([column[c] for c in _rate_columns(m, "v")], axis=1)
    a = np.stack([column[c] for c in _rate_columns(m, "a")], axis=1)
    if np.abs(v[-1]).max() > 1e-9 or np.abs(a[-1]).max() > 1e-9:
        raise FlexbaseError(f"path.file: {path.name} line {len(t) + 1}: a path ends at rest; allowed: v_* and a_* of "
                            f"the last row 0, got v = {v[-1].tolist()}, a = {a[-1].tolist()}")
    return t, p, v, a


def _file(value, robot) -> str:
    if not isinstance(value, str):
        raise FlexbaseError(f"path.file: must be a file name (a string), got {value!r}")
    read_trajectory(value, robot.m)  # checked now: a bad file is an error of the scenario
    return value


def _trajectory_duration(values) -> float:
    return float(_read_times(values["file"])[-1])


def _read_times(file: str) -> np.ndarray:
    import pandas as pd

    return pd.read_csv(file, usecols=["t"])["t"].to_numpy(dtype=float)


def _trajectory_plan(values, p0, shaper=None) -> Plan:
    """The file's samples interpolated: a quintic Hermite through p, v, a (scipy ``BPoly.from_derivatives``) when the
    file has v and a, else the degree-5 spline through p at rest at both ends (``make_interp_spline``); the first
    point, within :data:`START_TOLERANCE` of the tip's start, is taken as that start."""
    from scipy.interpolate import BPoly, make_interp_spline

    t, p, v, a = read_trajectory(values["file"], len(p0))
    off = float(np.linalg.norm(p[0, :3] - p0[:3]))
    if off > START_TOLERANCE:
        raise FlexbaseError(f"path.file: the first point {p[0].tolist()} is {off * 1e3:.2f} mm from the tip's start "
                            f"{np.round(p0, 6).tolist()}; allowed: at most {START_TOLERANCE * 1e3:g} mm")
    p = p.copy()
    p[0] = p0
    if v is None:
        return plan_of(make_interp_spline(t, p, k=5, bc_type=at_rest(p.shape[1])), end=p[-1])
    return plan_of(BPoly.from_derivatives(t, np.stack([p, v, a], axis=1)), end=p[-1])


#: Every path type by name.
PATH_TYPES: dict[str, PathType] = {
    "line": PathType(
        name="line",
        description="straight line from the initial tip by displacement, quintic rest-to-rest in duration",
        keys={"displacement": line_displacement, "duration": _duration},
        plan=lambda values, p0, shaper=None: line_plan(p0, values["displacement"], values["duration"]),
        path_error=_line_error,
    ),
    "waypoints": PathType(
        name="waypoints",
        description="through points at given times (a degree-5 spline, C2, at rest at the start and the last "
                    "point); the pose task with orientations",
        keys={"points": _points, "times": _times, "orientations": _orientations},
        optional=("orientations",),
        check=_waypoints_check,
        duration=lambda values: float(values["times"][-1]),
        plan=_waypoints_plan,
        waypoints=lambda values: ("points", values["points"], values["times"]),
    ),
    "circle": PathType(
        name="circle",
        description="an arc from the initial tip about the axis through center along normal, by angle, quintic "
                    "rest-to-rest in duration",
        keys={"center": _center, "normal": _normal, "angle": _angle, "duration": _duration},
        optional=("normal",),
        plan=_circle_plan,
        path_error=_circle_error,
    ),
    "trajectory": PathType(
        name="trajectory",
        description="samples of a CSV file (t, p_*, optional v_*, a_*), C2 interpolation",
        keys={"file": _file},
        files=("file",),
        duration=_trajectory_duration,
        plan=_trajectory_plan,
    ),
    "hold": PathType(
        name="hold",
        description="the tip keeps its initial position for duration (vibration damping with the tip still)",
        keys={"duration": _duration},
        plan=lambda values, p0, shaper=None: hold_plan(p0),
        end_time=_hold_end,
    ),
}


def path_plan(name: str, values: dict, p0, shaper=None) -> Plan:
    """The plan of the path of type ``name`` with its keys ``values`` from ``p0`` (m,) (:attr:`PathType.plan`)."""
    return PATH_TYPES[name].plan(values, np.asarray(p0, dtype=float), shaper)


def path_length(plan: Plan, c: int) -> float:
    """Length of a plan's geometric path (its first ``c`` components) [m], along its sampled points."""
    points = path_points(plan, c)
    return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))


def path_error(name: str, tip: np.ndarray, values: dict, p0: np.ndarray, plan: Plan) -> np.ndarray:
    """Distance (N,) of the tip positions (N, c) from the geometric path of type ``name`` [m], whatever the timing."""
    path = PATH_TYPES[name]
    if path.path_error is not None:
        return path.path_error(tip, values, p0)
    return plan_distance(tip, plan)


def end_time(name: str, t: np.ndarray, tip_des: np.ndarray, values: dict, plan: Plan) -> float | None:
    """When the reference reached the end of the path of type ``name`` [s] (None if never)."""
    path = PATH_TYPES[name]
    if path.end_time is not None:
        return path.end_time(t, tip_des, values, plan)
    return settled_at_end(t, tip_des, plan.end)


def waypoint_errors(name: str, t, tip, tip_des, values, delay: float) -> list:
    """The tip's distance [m] to each waypoint of a path of type ``name`` when the reference passes it (None where
    the run ended before the reference got there; empty for a type without waypoints, :attr:`PathType.waypoints`).

    The reference passes waypoint i (time t_i) when the desired tip is nearest to it within
    [t_i, t_i + ``delay``], ``delay`` the longest the controller's reference may lag its plan
    (:class:`flexbase.controllers.trajectory.Reference`: 0 for the plan itself, so at t_i exactly; for an
    input-shaped one, which passes the inner waypoints at t_i plus the shaper's mean delay and rests at the
    last one the shaper's duration after its time, that duration).  That instant is refined between samples
    (the desired tip's polyline there), and the tip, linearly interpolated, is measured there: its position,
    the first min(m, 3) components.
    """
    if PATH_TYPES[name].waypoints is None or len(t) < 2:
        return []
    _, pts, times = PATH_TYPES[name].waypoints(values)
    c = pts.shape[1]
    out = []
    for w, ti in zip(pts, times):
        window = np.flatnonzero((t >= ti - 1e-9) & (t <= ti + delay + 1e-9))
        near = int(window[np.argmin(np.linalg.norm(tip_des[window, :c] - w, axis=1))]) if window.size else -1
        if ti > t[-1] + 1e-9 or (delay > 0 and near == len(t) - 1 and ti + delay > t[-1] + 1e-9):
            out.append(None)  # the run ended before the reference got there (or while still nearing it)
            continue
        if delay == 0 or window.size < 2:  # at t_i: between the samples beside it
            j = min(max(int(np.searchsorted(t, ti)) - 1, 0), len(t) - 2)
            f = float(np.clip((ti - t[j]) / (t[j + 1] - t[j]), 0.0, 1.0))
        else:
            best = (np.inf, near, 0.0)
            for j in (near - 1, near):
                if 0 <= j < len(t) - 1:
                    a, ab = tip_des[j, :c], tip_des[j + 1, :c] - tip_des[j, :c]
                    f = float(np.clip((w - a) @ ab / (ab @ ab), 0.0, 1.0)) if ab @ ab > 0 else 0.0
                    best = min(best, (float(np.linalg.norm(a + f * ab - w)), j, f))
            _, j, f = best
        out.append(float(np.linalg.norm((1 - f) * tip[j, :c] + f * tip[j + 1, :c] - w)))
    return out


def path_keys() -> dict[str, list[str]]:
    """Every type's own ``[path]`` key -> the types that have it."""
    out: dict[str, list[str]] = {}
    for path in PATH_TYPES.values():
        for key in path.keys:
            out.setdefault(key, []).append(path.name)
    return out
