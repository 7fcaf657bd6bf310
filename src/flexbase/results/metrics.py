"""The summary metrics of SPEC sections 5 and 7, from a :class:`SimulationResult`."""

from __future__ import annotations

import numpy as np

#: Length of the final window of ``residual_base_deflection_m`` [s].
RESIDUAL_WINDOW_S = 1.0


def translational(result, about=None) -> np.ndarray:
    """Norm of the translational part of the base deflection over time (N,) [m].

    Planar chains deflect only by translation; URDF robots mark their
    prismatic base joints in ``result.params["prismatic"]``.  ``about`` (k,)
    [m or rad] measures the deflection from that base position instead of
    from zero (the vibration about the equilibrium ``params["xi_eq"]``).
    """
    mask = result.params.get("prismatic")
    xi = result.xi if about is None else result.xi - np.asarray(about, dtype=float)
    xi = xi if mask is None else xi[:, np.asarray(mask, dtype=bool)]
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

    The path is the segment from ``params["path_start"]`` along
    ``params["path_displacement"]``: unlike ``tip_err`` this does not care
    when the tip is where, so it judges a replanned timing.  Only the
    position part of the tip, its first min(m, 3) components as in
    ``tip_err``, is measured (a path without translation: the distance from
    its start).  The arrival time is the first sample whose whole desired tip
    (all m components) is the end point (None if never).
    """
    p0 = np.asarray(result.params["path_start"], dtype=float)
    d = np.asarray(result.params["path_displacement"], dtype=float)
    c = min(len(d), 3)
    rel, dp = result.tip[:, :c] - p0[:c], d[:c]
    s = np.clip(rel @ dp / (dp @ dp), 0.0, 1.0) if dp @ dp > 0 else np.zeros(len(rel))
    dist = np.linalg.norm(rel - s[:, None] * dp, axis=1)
    at_end = np.flatnonzero(np.linalg.norm(result.tip_des - (p0 + d), axis=1) <= 1e-12 * (1.0 + np.linalg.norm(d)))
    return dist, float(result.t[at_end[0]]) if at_end.size else None


def summarize(result) -> dict:
    """The summary.json object of SPEC section 5."""
    t = result.t
    empty = len(t) == 0
    defl = translational(result)
    xi_eq = result.params["xi_eq"]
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
        "locked_joints": dict(result.params["locked_joints"]),
        "max_tip_error_m": float(result.tip_err.max()) if not empty else 0.0,
        "rms_tip_error_m": float(np.sqrt(np.mean(result.tip_err**2))) if not empty else 0.0,
        "max_path_error_m": float(path_err.max()) if not empty else 0.0,
        "path_end_time_s": t_arrive,
        "max_joint_speed_rad_s": float(np.abs(result.dq).max()) if not empty else 0.0,
        "singularity_crossings_s": sign_changes(t, result.det_jvs),
        "vs_off_intervals_s": off_intervals(t, result.vs_active),
        "wall_time_s": float(result.wall_time_s),
        "compile_time_s": float(result.compile_time_s),
    }


#: The kind of each value :func:`summarize` writes, in its order (kinds: :data:`flexbase.results.store.KINDS`).
SUMMARY_KINDS = {
    "scenario": "string",
    "controller": "string",
    "plant": "string",
    "completed": "bool",
    "status": "string",
    "message": "string",
    "t_end": "number",
    "peak_base_deflection_m": "number",
    "residual_base_deflection_m": "number",
    "base_equilibrium": "numbers",
    "peak_base_vibration_m": "number",
    "residual_base_vibration_m": "number",
    "locked_joints": "named numbers",
    "max_tip_error_m": "number",
    "rms_tip_error_m": "number",
    "max_path_error_m": "number",
    "path_end_time_s": "number or null",
    "max_joint_speed_rad_s": "number",
    "singularity_crossings_s": "numbers",
    "vs_off_intervals_s": "intervals",
    "wall_time_s": "number",
    "compile_time_s": "number",
}


def is_summary(summary) -> bool:
    """Whether ``summary`` is one that :func:`summarize` makes: its keys, each value of its kind
    (:data:`SUMMARY_KINDS`); a stored case's check (:class:`flexbase.results.store.RecordStore`)."""
    from .store import conforms

    return conforms(summary, SUMMARY_KINDS)
