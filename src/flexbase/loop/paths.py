"""Path types: what a scenario's ``[path]`` table may ask the tip to do, each declared once (SPEC sections 6, 8).

A :class:`PathType` says everything the rest of flexbase needs of one
``type``: its own ``[path]`` keys and their checks (``duration`` is every
type's), the compiled reference the loop tracks, the points of the
geometric path (the reach check, the path length), the distance of the tip
from it (``max_path_error_m``) and when the reference reaches its end
(``path_end_time_s``).  Adding a path type is one entry of :data:`PATH_TYPES`.

A key whose name is a :class:`~flexbase.loop.scenario.Scenario` field
(``displacement``) is held there; the others in ``Scenario.path_keys``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..controllers.trajectory import line
from ..errors import FlexbaseError
from ..values import as_float_array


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
        Its own ``[path]`` keys (all required; ``type`` and ``duration`` are every type's): key ->
        ``check(value, robot) -> value`` (a one-line FlexbaseError naming ``path.KEY``).
    reference : callable
        ``reference(scenario, p0, modes) -> (ref_fn, ref_p)``: the compiled reference
        ``ref_fn(t, z, terms, k, ref_p) -> (p, v, a, z_next)`` (:mod:`flexbase.controllers.trajectory`)
        and its parameters; ``p0`` (m,) the tip at the start, ``modes`` the base modes there.
    points : callable
        ``points(values, p0) -> (S, c)``: points along the geometric path, in order [m] (c = min(m, 3);
        the reach check and the path length); ``values`` the type's keys by name.
    path_error : callable
        ``path_error(tip, values, p0) -> (N,)``: distance of the tip positions ``tip`` (N, c) from the
        geometric path [m], whatever the timing (``max_path_error_m``).
    end_time : callable
        ``end_time(t, tip_des, values, p0) -> float or None``: when the reference reaches its end
        [s] (``path_end_time_s``), from the logged desired tip (N, m).
    """

    name: str
    description: str
    keys: dict[str, Callable]
    reference: Callable
    points: Callable
    path_error: Callable
    end_time: Callable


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
    if np.linalg.norm(d[3:]) >= np.pi:
        raise FlexbaseError(
            "path.displacement: the rotation vector (values 4 to 6) must be shorter than pi rad, got "
            f"{np.linalg.norm(d[3:]):.4g}"
        )
    return d


def _line_points(values, p0) -> np.ndarray:
    d = values["displacement"]
    s = np.linspace(0.0, 1.0, 201)
    return p0[None, :3] + s[:, None] * d[None, :3]


def _line_error(tip, values, p0) -> np.ndarray:
    """Distance to the segment from ``p0`` along ``displacement`` (its first c components; without translation: the
    distance from its start)."""
    d = values["displacement"]
    c = tip.shape[1]
    rel, dp = tip - p0[:c], d[:c]
    s = np.clip(rel @ dp / (dp @ dp), 0.0, 1.0) if dp @ dp > 0 else np.zeros(len(rel))
    return np.linalg.norm(rel - s[:, None] * dp, axis=1)


def _line_end(t, tip_des, values, p0):
    """The first sample whose whole desired tip (all m components) is the end point (None if never)."""
    d = values["displacement"]
    at_end = np.flatnonzero(np.linalg.norm(tip_des - (p0 + d), axis=1) <= 1e-12 * (1.0 + np.linalg.norm(d)))
    return float(t[at_end[0]]) if at_end.size else None


#: Every path type by name.
PATH_TYPES: dict[str, PathType] = {
    "line": PathType(
        name="line",
        description="straight line from the initial tip by displacement, quintic rest-to-rest in duration",
        keys={"displacement": line_displacement},
        reference=lambda scenario, p0, modes: line(p0, scenario.displacement, scenario.duration),
        points=_line_points,
        path_error=_line_error,
        end_time=_line_end,
    ),
}


def path_length(name: str, values: dict, p0: np.ndarray) -> float:
    """Length of the geometric path of type ``name`` [m]: along its :attr:`PathType.points`."""
    points = PATH_TYPES[name].points(values, np.asarray(p0, dtype=float))
    return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))


def path_keys() -> dict[str, list[str]]:
    """Every type's own ``[path]`` key -> the types that have it."""
    out: dict[str, list[str]] = {}
    for path in PATH_TYPES.values():
        for key in path.keys:
            out.setdefault(key, []).append(path.name)
    return out
