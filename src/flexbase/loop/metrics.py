"""The summary metrics of SPEC sections 5 and 7, from a :class:`SimulationResult`; every key of ``summary.json``.

:data:`SUMMARY_KEYS` declares each key of ``summary.json`` once, with its
unit and meaning: :func:`summarize` makes the first ones,
:func:`flexbase.results.io.write_run` adds the rest; the tables of the README
and the docs are checked against it (``tests/results/test_result_folders.py``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .paths import end_time, path_error, waypoint_errors

#: Length of the final window of ``residual_base_deflection_m`` [s].
RESIDUAL_WINDOW_S = 1.0


class SummaryKey(NamedTuple):
    """One key of ``summary.json``: its unit (``""``: none, e.g. a name, a flag or a table), its meaning and, for a
    key :func:`summarize` writes, the kind of its value (a name of :data:`flexbase.results.store.KINDS`).

    ``reported``: the value comes from the controller's report of its run
    (:attr:`flexbase.controllers.base.ControlLaw.report`; null for a controller that reports none); ``fields``:
    the keys of an object value, each with its unit and meaning.
    """

    unit: str
    meaning: str
    kind: str | None = None
    reported: bool = False
    fields: dict | None = None


#: The keys of ``ocp``: ``optimal``'s solve (SPEC section 9's four, then the grid's and whether it was read back),
#: ``mpc``'s solves (SPEC's three, then its failed solves, horizon, rate and grid).
OCP_FIELDS = {
    "solver": SummaryKey("", "optimal: fddp, or box-fddp within torque limits"),
    "iterations": SummaryKey("", "optimal: the solver's iterations, every stage of the solve"),
    "cost": SummaryKey("J s", "optimal: the problem's cost at the solution"),
    "solve_time_s": SummaryKey("s", "optimal: wall time of the solve (the first one's when read back)"),
    "converged": SummaryKey("", "optimal: the last stage stopped on its tolerance, not its iteration budget"),
    "nodes": SummaryKey("", "optimal: nodes of the problem's grid"),
    "dt_s": SummaryKey("s", "both: node spacing, a whole number of control steps"),
    "stored": SummaryKey("", "optimal: the solution was read back from a store of an earlier run"),
    "solves": SummaryKey("", "mpc: problems solved"),
    "solve_time_median_s": SummaryKey("s", "mpc: median wall time of a solve"),
    "solve_time_max_s": SummaryKey("s", "mpc: the longest"),
    "failed_solves": SummaryKey("", "mpc: solves whose iterates went non-finite (the previous solution went on)"),
    "horizon_s": SummaryKey("s", "mpc: length of the receding horizon"),
    "rate_hz": SummaryKey("Hz", "mpc: solves per second"),
}


#: Every key of summary.json, in its order: :func:`summarize`'s, then what ``write_run`` adds (:data:`WRITTEN_KEYS`).
SUMMARY_KEYS = {
    "scenario": SummaryKey("", "the scenario's name", "string"),
    "controller": SummaryKey("", "the controller's name", "string"),
    "plant": SummaryKey("", "the plant's name", "string"),
    "completed": SummaryKey("", "true when the whole simulated time ran without divergence", "bool"),
    "status": SummaryKey("", "ok, diverged, limit (stopped at a joint limit) or interrupted", "string"),
    "message": SummaryKey("", "why the run did not complete (empty when it did)", "string"),
    "t_end": SummaryKey("s", "last simulated time", "number"),
    "peak_base_deflection_m": SummaryKey("m", "max over time of the norm of the translational base deflection",
                                         "number"),
    "residual_base_deflection_m": SummaryKey("m", "the same over the last 1 s of the run", "number"),
    "base_equilibrium": SummaryKey("m or rad", "the base's static equilibrium under gravity, k values", "numbers"),
    "peak_base_vibration_m": SummaryKey("m", "peak_base_deflection_m of xi - xi_eq", "number"),
    "residual_base_vibration_m": SummaryKey("m", "residual_base_deflection_m of xi - xi_eq", "number"),
    "locked_joints": SummaryKey("m or rad", "the URDF joints held fixed, {name: position}", "named numbers"),
    "max_tip_error_m": SummaryKey("m", "max over the run of the distance from the desired to the actual tip", "number"),
    "rms_tip_error_m": SummaryKey("m", "its RMS over the run", "number"),
    "max_path_error_m": SummaryKey("m", "max distance of the tip from the geometric path, whatever the timing",
                                   "number"),
    "path_end_time_s": SummaryKey("s", "when the reference reaches the path's end (null if never)", "number or null"),
    "waypoint_errors_m": SummaryKey("m", "waypoints paths: the tip's distance to each point when the reference passes "
                                         "it (null: not reached; empty for other paths)", "numbers or nulls"),
    "max_joint_speed_rad_s": SummaryKey("rad/s", "max over time and joints of |dq|", "number"),
    "joint_limits": SummaryKey("s, rad", "per joint with a limit that applied: seconds outside its position limits "
                               "(position_violations), above its speed limit (velocity_violations), and the smallest "
                               "signed distance to a position limit (min_position_margin_rad, < 0: outside)",
                               "tables of named numbers"),
    "singularity_crossings_s": SummaryKey("s", "times where det J_vs changes sign", "numbers"),
    "vs_off_intervals_s": SummaryKey("s", "[start, end] of each interval where vibration suppression is off",
                                     "intervals"),
    "ocp": SummaryKey("", "optimal and mpc: their optimal-control solves, an object (OCP_FIELDS); null for other "
                          "controllers", "object or null", reported=True, fields=OCP_FIELDS),
    "wall_time_s": SummaryKey("s", "time spent in the simulation loop, compiling left out", "number"),
    "compile_time_s": SummaryKey("s", "time numba spent compiling the run's code (0: all from the cache)", "number"),
    "flexbase_version": SummaryKey("", "the version that ran"),
    "robot": SummaryKey("", "the robot: a preset name or its robot TOML's path"),
    "settings": SummaryKey("", "the fully resolved scenario that ran, every gain included (flexbase run DIR)"),
    "warnings": SummaryKey("", "what the run warns about (also printed on stderr)"),
}
#: The keys that :func:`flexbase.results.io.write_run` adds to :func:`summarize`'s.
WRITTEN_KEYS = ("flexbase_version", "robot", "settings", "warnings")
#: The keys a controller's report gives (:attr:`flexbase.controllers.base.ControlLaw.report`).
REPORTED_KEYS = tuple(key for key, k in SUMMARY_KEYS.items() if k.reported)
#: The kind of each value :func:`summarize` writes, in its order (from :data:`SUMMARY_KEYS`).
SUMMARY_KINDS = {key: k.kind for key, k in SUMMARY_KEYS.items() if key not in WRITTEN_KEYS}


def translational(result, about=None) -> np.ndarray:
    """Norm of the translational part of the base deflection over time (N,) [m].

    Only the prismatic base coordinates count (``result.info.prismatic``;
    planar chains deflect only by translation).  ``about`` (k,) [m or rad]
    measures the deflection from that base position instead of from zero
    (the vibration about the equilibrium ``result.info.xi_eq``).
    """
    xi = result.xi if about is None else result.xi - np.asarray(about, dtype=float)
    xi = xi[:, np.asarray(result.info.prismatic, dtype=bool)]
    return np.linalg.norm(xi, axis=1) if xi.shape[1] else np.zeros(len(result.t))


def sign_changes(t: np.ndarray, y: np.ndarray) -> list[float]:
    """Times where ``y`` changes sign, linearly interpolated between samples [s]."""
    s = np.sign(y)
    idx = np.flatnonzero(s[:-1] * s[1:] < 0)
    return [float(t[i] + (t[i + 1] - t[i]) * y[i] / (y[i] - y[i + 1])) for i in idx]


def off_intervals(t: np.ndarray, active: np.ndarray) -> list[list[float]]:
    """[start, end] pairs [s] of the runs of samples where ``active`` is 0."""
    off = np.concatenate([[False], active < 0.5, [False]])
    edges = np.flatnonzero(np.diff(off.astype(int)))
    return [[float(t[a]), float(t[b - 1])] for a, b in zip(edges[::2], edges[1::2])]


def path_deviation(result) -> tuple[np.ndarray, float | None]:
    """Distance of the tip from the geometric path (N,) [m], and when the reference reached the end [s].

    Both by the path's type (:func:`flexbase.loop.paths.path_error`, :func:`flexbase.loop.paths.end_time`;
    ``line``: the distance to the segment; by default the distance to the path's plan, and the first sample from
    which the desired tip stays at its end, None if never), from ``result.info`` (the path's type, start, keys
    and plan).  Unlike ``tip_err`` the distance does not care when the tip is where, so it judges a replanned
    or shaped timing.  Only the position part of the tip, its first min(m, 3) components as in ``tip_err``, is
    measured.
    """
    info = result.info
    p0 = np.asarray(info.path_start, dtype=float)
    c = min(len(p0), 3)
    dist = path_error(info.path_type, result.tip[:, :c], info.path, p0, info.plan)
    return dist, end_time(info.path_type, result.t, result.tip_des, info.path, info.plan)


def joint_limit_summary(result) -> dict:
    """``joint_limits`` of summary.json (SPEC section 8) from the logged samples and the run's limits.

    Each logged sample counts for one log interval; only joints with a finite
    limit of the kind appear (planar chains and ``[limits] ... = "none"``:
    empty tables).
    """
    lim = result.info.limits
    q, dq = result.q, result.dq
    interval = float(result.t[1] - result.t[0]) if len(result.t) > 1 else 0.0
    out = {"position_violations": {}, "velocity_violations": {}, "min_position_margin_rad": {}}
    for j, name in enumerate(lim.names):
        if np.isfinite(lim.q_min[j]) or np.isfinite(lim.q_max[j]):
            margin = np.minimum(q[:, j] - lim.q_min[j], lim.q_max[j] - q[:, j])
            out["position_violations"][name] = interval * int(np.sum(margin < 0))
            if len(margin):
                out["min_position_margin_rad"][name] = float(margin.min())
        if np.isfinite(lim.dq_max[j]):
            out["velocity_violations"][name] = interval * int(np.sum(np.abs(dq[:, j]) > lim.dq_max[j]))
    return out


def summarize(result) -> dict:
    """The summary.json object of SPEC section 5."""
    t = result.t
    empty = len(t) == 0
    defl = translational(result)
    xi_eq = result.info.xi_eq
    vib = translational(result, about=xi_eq)
    path_err, t_arrive = path_deviation(result) if not empty else (None, None)
    window = t >= (t[-1] - RESIDUAL_WINDOW_S) if not empty else np.zeros(0, bool)
    return {
        "scenario": result.scenario,
        "controller": result.controller,
        "plant": result.plant,
        "completed": result.completed,
        "status": result.status,
        "message": result.message,
        "t_end": float(t[-1]) if not empty else 0.0,
        "peak_base_deflection_m": float(defl.max()) if not empty else 0.0,
        "residual_base_deflection_m": float(defl[window].max()) if not empty else 0.0,
        "base_equilibrium": [float(v) for v in xi_eq],
        "peak_base_vibration_m": float(vib.max()) if not empty else 0.0,
        "residual_base_vibration_m": float(vib[window].max()) if not empty else 0.0,
        "locked_joints": dict(result.info.locked_joints),
        "max_tip_error_m": float(result.tip_err.max()) if not empty else 0.0,
        "rms_tip_error_m": float(np.sqrt(np.mean(result.tip_err**2))) if not empty else 0.0,
        "max_path_error_m": float(path_err.max()) if not empty else 0.0,
        "path_end_time_s": t_arrive,
        "waypoint_errors_m": waypoint_errors(result.info.path_type, t, result.tip, result.tip_des, result.info.path,
                                             result.info.reference_delay),
        "max_joint_speed_rad_s": float(np.abs(result.dq).max()) if not empty else 0.0,
        "joint_limits": joint_limit_summary(result),
        "singularity_crossings_s": sign_changes(t, result.det_jvs),
        "vs_off_intervals_s": off_intervals(t, result.vs_active),
        **{key: result.report.get(key) for key in REPORTED_KEYS},
        "wall_time_s": float(result.wall_time_s),
        "compile_time_s": float(result.compile_time_s),
    }
