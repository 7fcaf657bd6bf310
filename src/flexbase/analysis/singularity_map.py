"""Singularity maps: where det J_vs = 0 lies in joint space and over the workspace, with a run's path on top.

``flexbase singularity-map`` writes, for the arm on its undeflected base:

``joint_space.png`` / ``joint_space.csv``
    det J_vs over the last two joints (q2, q3 for a 3R arm) with the earlier
    joints held at the run's values where it crosses det J_vs = 0 (one panel
    per crossing; the start configuration if it never crosses).  Colour:
    sign and magnitude (symmetric log, linear inside ``|det J_vs|`` <
    1/b_b_threshold, the band in which ``pinv-vs`` switches its vibration
    suppression off).  Black line: det J_vs = 0 (algorithmic singularity);
    crosses: det(J J^T) = 0 (kinematic singularity).  The run's path q(t) is
    drawn over it: in the panel of a crossing the path meets the black line
    exactly at the crossing (elsewhere it is a projection, q1 differs).
``workspace.png`` / ``workspace.csv``
    For every tip position on a grid, its self-motion manifold
    (:func:`flexbase.analysis.self_motion.self_motion`): how many connected
    loops it has, how many algorithmic singularities lie on it, the share of
    it (by joint-space arc length) where ``|det J_vs|`` >= 1/b_b_threshold, and
    whether one of its loops is free of algorithmic singularities.  The
    kinematic boundary (outer and inner reach) is drawn, and the run's tip
    path with its crossings.
``self_motion.png``
    det J_vs along the self-motion manifold of the tip position where the
    run crosses, with the run's configuration marked: it sits on a zero.
``path.csv``, ``summary.json``
    The run's q(t), tip(t), logged det J_vs and the map's det J_vs at q(t);
    the crossings (times, configurations and tip positions where the map's
    det J_vs changes sign along q(t)).

Any other robot (:func:`conditioning_statistics`): the joint space and the
workspace are sampled, and, base undeflected, the vibration-suppression
conditioning is computed at every sample: det J_vs as the controller
computes it (det J_vs when square, else the volume of J_vs, see
:func:`flexbase.dynamics.linalg.extended_jacobian`) and sigma_min(H_bm P),
P = I - J^+ J.

``samples.csv``
    Joint-space samples: configurations drawn uniformly within the arm's
    joint limits (seeded).
``workspace_samples.csv``, ``workspace.png``
    Workspace samples: tip points drawn uniformly in the reach ball of
    :func:`flexbase.robots.reach.reach_of` (seeded), each taken to the
    configuration nearest q_ref by :class:`flexbase.analysis.ik.TipIK`
    (within the joint limits, base at its static equilibrium); points it
    cannot reach are *outside* (grey, left out of the statistics).  A
    configuration a user starts from is one such IK solution, so this is the
    distribution a sweep's start points see; the joint-space one weighs every
    configuration alike.
``distribution.png``, ``summary.json``
    Both distributions (the workspace one under ``workspace``), the share of
    each in the switched-off band ``|det J_vs|`` < 1/b_b_threshold, and,
    for a given run, the same along its path.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import FlexbaseError
from ..loop.metrics import sign_changes
from ..loop.scenario import Scenario
from ..loop.simulate import simulate
from ..results.store import atomic, prepare_dir, write_json
from ..robots.build import joint_limits
from ..robots.model import Robot
from ..robots.reach import reach_of
from ..values import scalar
from .ik import TipIK, sampling_ranges
from .self_motion import nearest_configuration, require_planar, self_motion, singularity_measures, wrap

#: Most joint-space grid points per axis (0.25 degree steps; each panel then has 2.1 million points).
#: The band |det J_vs| < 1/PAPER_THRESHOLD the maps draw where a scenario gives no b_b_threshold: the paper's
#: (its unit is that of 1/det J_vs; pinv-vs's default switch, vs_cutoff, is not a band of det J_vs).
PAPER_THRESHOLD = 1.0e4
MAX_RESOLUTION = 1441
#: Most workspace grid points per axis (each point computes a self-motion manifold).
MAX_WORKSPACE_RESOLUTION = 201


def joint_space_map(robot: Robot, q_fixed, resolution: int = 361) -> pd.DataFrame:
    """det J_vs and det(J J^T) over the last two joints on [-pi, pi]^2, earlier joints at ``q_fixed``.

    Parameters
    ----------
    robot : Robot
        A planar chain with k = n - 2.
    q_fixed : array_like, shape (n,)
        Configuration whose first n - 2 joint angles are held [rad].
    resolution : int
        Grid points per axis (odd values include 0 and +-pi, where the
        kinematic singularities of a planar chain lie).

    Returns
    -------
    DataFrame
        Columns ``q_1..q_n`` [rad], ``det_jvs``, ``det_jjt``; resolution^2 rows,
        the last joint varying fastest.
    """
    n = robot.n
    axis = np.linspace(-np.pi, np.pi, resolution)
    a, b = np.meshgrid(axis, axis, indexing="ij")
    Q = np.tile(np.asarray(q_fixed, dtype=float), (a.size, 1))
    Q[:, n - 2], Q[:, n - 1] = a.ravel(), b.ravel()
    det_jvs, det_jjt = singularity_measures(robot, Q)
    frame = pd.DataFrame(Q, columns=[f"q_{j + 1}" for j in range(n)])
    frame["det_jvs"], frame["det_jjt"] = det_jvs, det_jjt
    return frame


def _arc_weights(loop: np.ndarray) -> np.ndarray:
    """Joint-space arc length [rad] that each point of a closed loop (M, n) stands for."""
    seg = np.linalg.norm(wrap(np.roll(loop, -1, axis=0) - loop), axis=1)
    return 0.5 * (seg + np.roll(seg, 1))


def manifold_stats(robot: Robot, tip, q_ref, b_b_threshold: float = PAPER_THRESHOLD, samples: int = 181) -> dict:
    """Where the algorithmic singularities lie on the self-motion manifold of one tip position.

    Parameters
    ----------
    robot : Robot
        A planar 3R arm (n = 3, k = 1).
    tip : array_like, shape (2,)
        Tip position [m].
    q_ref : array_like, shape (3,)
        Reference of the start-configuration rule [rad].
    b_b_threshold : float
        |det J_vs| < 1/b_b_threshold counts as near-singular [kg m^3].
    samples : int
        Points per elbow branch of each loop.

    Returns
    -------
    dict
        ``components`` (0 outside the workspace, 1 or 2 loops);
        ``algorithmic_singularities``: sign changes of det J_vs around the loops;
        ``regular_share``: share of the manifold's arc length with
        |det J_vs| >= 1/b_b_threshold (NaN outside);
        ``singular_free_loop``: a loop without a sign change exists;
        ``det_jvs_nearest``: det J_vs at the configuration nearest ``q_ref``
        (:func:`~flexbase.analysis.self_motion.nearest_configuration`; NaN outside).
    """
    loops = self_motion(robot, tip, samples)
    if not loops:
        return {"components": 0, "algorithmic_singularities": 0, "regular_share": np.nan, "singular_free_loop": False,
                "det_jvs_nearest": np.nan}
    changes, regular, total, free = 0, 0.0, 0.0, False
    for loop in loops:
        det = singularity_measures(robot, loop)[0]
        c = int(np.count_nonzero(np.sign(det) != np.sign(np.roll(det, -1))))
        w = _arc_weights(loop)
        changes += c
        free |= c == 0
        regular += float(w[np.abs(det) >= 1.0 / b_b_threshold].sum())
        total += float(w.sum())
    nearest = singularity_measures(robot, nearest_configuration(robot, tip, q_ref))[0][0]
    return {"components": len(loops), "algorithmic_singularities": changes, "regular_share": regular / total,
            "singular_free_loop": free, "det_jvs_nearest": float(nearest)}


def workspace_map(
    robot: Robot, q_ref, resolution: int = 61, b_b_threshold: float = PAPER_THRESHOLD, samples: int = 181
) -> pd.DataFrame:
    """:func:`manifold_stats` for every tip position of a square grid over the outer reach.

    Returns
    -------
    DataFrame
        Columns ``x``, ``y`` [m] and the keys of :func:`manifold_stats`; x varies fastest.
    """
    require_planar(robot, "the workspace map", n=3)
    _, outer = robot.reach()
    axis = np.linspace(-outer, outer, resolution)
    rows = [
        {"x": x, "y": y, **manifold_stats(robot, (x, y), q_ref, b_b_threshold, samples)} for y in axis for x in axis
    ]
    return pd.DataFrame(rows)


def _crossings(result, det_jvs) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """(t [s], q (n,), tip (2,)) at every sign change of ``det_jvs`` (N,) along the run, linearly interpolated."""
    at = lambda t_c, a: np.array([np.interp(t_c, result.t, col) for col in a.T])  # noqa: E731
    return [(t_c, at(t_c, result.q), at(t_c, result.tip)) for t_c in sign_changes(result.t, det_jvs)]


def _grid_count(name: str, value, most: int) -> int:
    """A whole number of grid points per axis, from 2 to ``most``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 2 <= value <= most:
        raise FlexbaseError(f"{name}: must be a whole number of grid points per axis from 2 to {most}, got {value!r}")
    return int(value)


def _on(robot: Robot, scenario: Scenario) -> Scenario:
    """``scenario`` run on ``robot``; a one-line error unless its own robot has the same k, n and task."""
    if (scenario.robot.k, scenario.robot.n, scenario.robot.task) != (robot.k, robot.n, robot.task):
        raise FlexbaseError(
            f"--scenario: {scenario.name} is written for robot {scenario.robot.name} (k = {scenario.robot.k}, "
            f"n = {scenario.robot.n}), the map is of {robot.name} (k = {robot.k}, n = {robot.n}); "
            "allowed: a scenario for a robot with the same k, n and task"
        )
    return scenario if scenario.robot is robot else scenario.replace(robot=robot)


def _write_csv(frame: pd.DataFrame, path: Path) -> None:
    with atomic(path) as tmp:
        frame.to_csv(tmp, index=False)


def _broken(values: np.ndarray) -> np.ndarray:
    """Wrapped angles with NaN inserted where they jump by more than pi (no lines across the wrap)."""
    values = wrap(values)
    jump = np.flatnonzero(np.abs(np.diff(values)) > np.pi)
    return np.insert(values, jump + 1, np.nan)


def _joint_figure(robot, frames, q_fixed, result, crossings, threshold, path: Path) -> None:
    import matplotlib.pyplot as plt
    from matplotlib.colors import SymLogNorm

    n = robot.n
    fig, axes = plt.subplots(1, len(frames), figsize=(6.2 * len(frames), 5.4), constrained_layout=True, squeeze=False)
    vmax = max(float(np.abs(f["det_jvs"]).max()) for f in frames)
    norm = SymLogNorm(linthresh=1.0 / threshold, vmin=-vmax, vmax=vmax)
    for ax, frame, qf, cross in zip(axes[0], frames, q_fixed, crossings):
        res = int(round(np.sqrt(len(frame))))
        a = frame[f"q_{n - 1}"].to_numpy().reshape(res, res)
        b = frame[f"q_{n}"].to_numpy().reshape(res, res)
        d = frame["det_jvs"].to_numpy().reshape(res, res)
        jjt = frame["det_jjt"].to_numpy()
        mesh = ax.pcolormesh(a, b, d, norm=norm, cmap="RdBu_r", shading="auto")
        ax.contour(a, b, d, levels=[0.0], colors="k", linewidths=1.2)
        kin = jjt <= 1e-9 * jjt.max()
        ax.plot(frame[f"q_{n - 1}"][kin], frame[f"q_{n}"][kin], "kx", ms=8, mew=2, label="det J J$^T$ = 0 (kinematic)")
        ax.plot([], [], "k-", label="det J$_{vs}$ = 0 (algorithmic)")
        ax.plot(
            _broken(result.q[:, n - 2]),
            _broken(result.q[:, n - 1]),
            color="tab:green",
            lw=2,
            label=f"{result.scenario} q(t)",
        )
        ax.plot(*wrap(result.q[0, n - 2 :]), "o", color="tab:green", ms=7, label="start")
        if cross is not None:
            t_c, q_c, _ = cross
            ax.plot(*wrap(q_c[n - 2 :]), "*", color="gold", mec="k", ms=16, label=f"crossing t = {t_c:.3f} s")
        fixed = ", ".join(f"q{j + 1} = {qf[j]:.3f}" for j in range(n - 2))
        ax.set(xlabel=f"q{n - 1} [rad]", ylabel=f"q{n} [rad]", title=f"det J$_{{vs}}$ at {fixed} rad", aspect="equal")
        ax.legend(fontsize=8, loc="lower left")
    fig.colorbar(mesh, ax=axes[0, -1], label="det J$_{vs}$ (symmetric log)")
    fig.suptitle(f"{robot.name}: joint-space singularity map, base undeflected")
    with atomic(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def _workspace_figure(robot, ws, result, crossings, threshold, path: Path) -> None:
    import matplotlib.pyplot as plt
    from matplotlib.colors import SymLogNorm

    res = int(round(np.sqrt(len(ws))))
    x = ws["x"].to_numpy().reshape(res, res)
    y = ws["y"].to_numpy().reshape(res, res)
    outside = ws["components"].to_numpy().reshape(res, res) == 0
    panels = [
        ("components", "loops of the self-motion manifold", "viridis", (0, 2)),
        ("algorithmic_singularities", "algorithmic singularities on the manifold", "magma_r", None),
        ("regular_share", "share of the manifold with |det J$_{vs}$| >= 1/b$_b$ threshold", "viridis", None),
        ("det_jvs_nearest", "det J$_{vs}$ at the configuration nearest q$_{ref}$", "RdBu_r", "symlog"),
    ]
    inner, outer = robot.reach()
    fig, axes = plt.subplots(2, 2, figsize=(12, 11), constrained_layout=True)
    for ax, (key, title, cmap, lim) in zip(axes.flat, panels):
        z = np.ma.masked_where(outside, ws[key].to_numpy(dtype=float).reshape(res, res))
        if lim == "symlog":
            vmax = float(np.abs(z).max())
            scale = {"norm": SymLogNorm(linthresh=1.0 / threshold, vmin=-vmax, vmax=vmax)}
        else:
            scale = {"vmin": lim and lim[0], "vmax": lim and lim[1]}
        mesh = ax.pcolormesh(x, y, z, cmap=cmap, shading="auto", **scale)
        fig.colorbar(mesh, ax=ax, shrink=0.8)
        for r in (inner, outer):
            if r > 0:
                ax.add_patch(plt.Circle((0, 0), r, fill=False, color="k", lw=1.5))
        ax.plot(
            result.tip_des[:, 0], result.tip_des[:, 1], color="tab:green", lw=2, label=f"{result.scenario} tip path"
        )
        ax.plot(*result.tip[0], "o", color="tab:green", ms=7)
        for t_c, _, tip_c in crossings:
            ax.plot(*tip_c, "*", color="gold", mec="k", ms=16, label=f"crossing t = {t_c:.3f} s")
        ax.set(xlabel="x [m]", ylabel="y [m]", title=title, aspect="equal")
        ax.legend(fontsize=8, loc="lower left")
    fig.suptitle(
        f"{robot.name}: self-motion manifolds over the workspace (white: out of reach; black circle: kinematic "
        "boundary)"
    )
    with atomic(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def _self_motion_figure(robot, crossings, threshold, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        len(crossings), 1, figsize=(9, 3.2 * len(crossings)), constrained_layout=True, squeeze=False
    )
    for ax, (t_c, q_c, tip_c) in zip(axes[:, 0], crossings):
        loops = self_motion(robot, tip_c, 721)
        for j, loop in enumerate(loops):
            det = singularity_measures(robot, loop)[0]
            s = np.cumsum(_arc_weights(loop))
            ax.plot(s, det, lw=1.5, label=f"loop {j + 1}")
            near = np.linalg.norm(wrap(loop - q_c), axis=1)
            i = int(np.argmin(near))
            if near[i] < 0.05:
                ax.plot(s[i], det[i], "*", color="gold", mec="k", ms=14, label=f"run at t = {t_c:.3f} s")
        ax.axhline(0.0, color="k", lw=0.8)
        ax.axhspan(-1.0 / threshold, 1.0 / threshold, color="tab:red", alpha=0.2, lw=0, label="pinv-vs suppression off")
        ax.set(xlabel="arc length along the self-motion manifold [rad]", ylabel="det J$_{vs}$",
               title=f"self-motion manifold of tip ({tip_c[0]:.3f}, {tip_c[1]:.3f}) m")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    with atomic(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def singularity_map(robot: Robot, scenario: Scenario, out, resolution: int = 361, workspace_resolution: int = 61,
                    progress: bool = True) -> dict:
    """Run ``scenario`` on ``robot`` and write the joint-space and workspace maps with its path (module docstring).

    Parameters
    ----------
    robot : Robot
        A planar 3R arm (n = 3, k = 1).
    scenario : Scenario
        The run whose path is drawn (simulated on ``robot``).
    out : str or Path
        Output folder.
    resolution, workspace_resolution : int
        Grid points per axis of the joint-space map (2 to :data:`MAX_RESOLUTION`) and
        the workspace map (2 to :data:`MAX_WORKSPACE_RESOLUTION`).
    progress : bool
        Say on stderr which stage is running.

    Returns
    -------
    dict
        What ``summary.json`` holds: the run's status and the crossings of
        the map's det J_vs = 0 along the run's q(t).
    """
    require_planar(robot, "the singularity map", n=3)
    resolution = _grid_count("--resolution", resolution, MAX_RESOLUTION)
    workspace_resolution = _grid_count("--workspace-resolution", workspace_resolution, MAX_WORKSPACE_RESOLUTION)
    scenario = _on(robot, scenario)
    say = (
        (lambda text: print(f"singularity-map: {text}", file=sys.stderr, flush=True))
        if progress
        else (lambda text: None)
    )
    root = prepare_dir(out)
    say(f"simulating {scenario.name} with {scenario.controller}")
    result = simulate(scenario)
    det_jvs_map = singularity_measures(robot, result.q)[0]
    crossings = _crossings(result, det_jvs_map)
    threshold = PAPER_THRESHOLD if scenario.b_b_threshold is None else scenario.b_b_threshold
    q_fixed = [q for _, q, _ in crossings[:3]] or [result.q[0]]
    say(f"joint-space map: {len(q_fixed)} panel(s) of {resolution} x {resolution} points")
    frames = [joint_space_map(robot, q, resolution) for q in q_fixed]
    _write_csv(pd.concat([f.assign(panel=i) for i, f in enumerate(frames)]), root / "joint_space.csv")
    _joint_figure(robot, frames, q_fixed, result, crossings[:3] or [None], threshold, root / "joint_space.png")
    say(f"workspace map: {workspace_resolution} x {workspace_resolution} tip positions, a self-motion manifold each")
    ws = workspace_map(robot, scenario.q0, workspace_resolution, threshold)
    _write_csv(ws, root / "workspace.csv")
    _workspace_figure(robot, ws, result, crossings, threshold, root / "workspace.png")
    if crossings:
        _self_motion_figure(robot, crossings[:3], threshold, root / "self_motion.png")
    cols = {"t": result.t, **{f"q_{j + 1}": result.q[:, j] for j in range(robot.n)},
            "tip_x": result.tip[:, 0], "tip_y": result.tip[:, 1], "det_jvs": result.det_jvs,
            "det_jvs_map": det_jvs_map}
    _write_csv(pd.DataFrame(cols), root / "path.csv")
    inside = ws["components"] > 0
    summary = {
        "robot": robot.name,
        "scenario": scenario.name,
        "controller": scenario.controller,
        "status": result.status,
        "crossings": [{"t_s": t, "q_rad": q.tolist(), "tip_m": tip.tolist()} for t, q, tip in crossings],
        "q_ref_rad": scenario.q0.tolist(),
        "workspace_points_inside": int(inside.sum()),
        "workspace_points_with_a_singular_free_loop": int(ws["singular_free_loop"].sum()),
        "algorithmic_singularities_per_manifold_range": [
            int(v) for v in ws.loc[inside, "algorithmic_singularities"].agg(["min", "max"])
        ],
        "regular_share_range": [float(v) for v in ws.loc[inside, "regular_share"].agg(["min", "max"])],
    }
    write_json(root / "summary.json", summary)
    return summary


def conditioning(robot: Robot, Q) -> tuple[np.ndarray, np.ndarray]:
    """det J_vs as ``pinv-vs`` computes it and sigma_min(H_bm P) at joint configurations Q (N, n), base undeflected.

    Returns
    -------
    det_jvs, sigma_min : ndarray, shape (N,)
    """
    from ..dynamics.linalg import det_jvs
    from ..dynamics.pinocchio import build_pinocchio, pinocchio_terms

    pm = build_pinocchio(robot)
    k, n = robot.k, robot.n
    det, smin = np.empty(len(Q)), np.empty(len(Q))
    for i, q in enumerate(np.atleast_2d(Q)):
        M, _, Jt, *_ = pinocchio_terms(np.concatenate([np.zeros(k), q, np.zeros(k + n)]), pm)
        J, H_bm = np.ascontiguousarray(Jt[:, k:]), np.ascontiguousarray(M[:k, k:])
        det[i] = det_jvs(J, H_bm)
        P = np.eye(n) - np.linalg.pinv(J) @ J
        smin[i] = np.linalg.svd(H_bm @ P, compute_uv=False)[-1]
    return det, smin


#: Tip points drawn in the workspace by default (each needs an IK solve: a few ms, up to ~0.1 s outside).
WORKSPACE_SAMPLES = 300
#: Most joint-space samples (each is a Pinocchio evaluation and an SVD) and most workspace samples (an IK solve each).
MAX_SAMPLES, MAX_WORKSPACE_SAMPLES = 1_000_000, 100_000


def _quantiles(values: np.ndarray) -> dict:
    return {f"p{round(100 * q)}": float(np.quantile(values, q)) for q in (0.01, 0.05, 0.5, 0.95)}


def _count(name: str, value, least: int, most: int | None = None) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or value < least or (most is not None and value > most):
        allowed = f">= {least}" if most is None else f"from {least} to {most}"
        raise FlexbaseError(f"{name}: must be a whole number {allowed}, got {value!r}")
    return value


def check_sampling(samples, workspace, seed, b_b_threshold) -> float:
    """Check the options of :func:`conditioning_statistics` (one-line errors naming the flag); the threshold."""
    _count("--samples", samples, 10, MAX_SAMPLES)
    _count("--workspace-samples", workspace, 10, MAX_WORKSPACE_SAMPLES)
    _count("--seed", seed, 0)
    threshold = scalar("--b-b-threshold", b_b_threshold)
    if not threshold > 0:
        raise FlexbaseError(f"--b-b-threshold: must be a finite number > 0, got {threshold:g}")
    return threshold


def workspace_samples(robot: Robot, q_ref, samples: int, rng: np.random.Generator) -> pd.DataFrame:
    """Tip points drawn uniformly in the reach ball (disc for a planar chain) of
    :func:`flexbase.robots.reach.reach_of`, each solved by :class:`flexbase.analysis.ik.TipIK` (nearest ``q_ref``,
    within the joint limits, base at its static equilibrium).

    Returns
    -------
    DataFrame
        Columns ``x``, ``y`` (``z``) [m], ``reached`` (False: outside the workspace), ``q_1..q_n`` [rad or m,
        NaN outside]; one row per sample.
    """
    ik = TipIK(robot)
    d = ik.dim
    direction = rng.normal(size=(samples, d))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    radius = ik.outer * rng.random(samples) ** (1.0 / d)  # uniform in the ball
    points = ik.centre[:d] + radius[:, None] * direction
    Q = np.full((samples, robot.n), np.nan)
    for i, p in enumerate(points):
        q = ik.solve(p, q_ref)
        if q is not None:
            Q[i] = q
    frame = pd.DataFrame(points, columns=list("xyz"[:d]))
    frame["reached"] = ~np.isnan(Q[:, 0])
    return frame.join(pd.DataFrame(Q, columns=[f"q_{j + 1}" for j in range(robot.n)]))


def conditioning_statistics(robot: Robot, out, samples: int = 2000, seed: int = 0,
                            b_b_threshold: float = PAPER_THRESHOLD, scenario: Scenario | None = None,
                            workspace: int = WORKSPACE_SAMPLES) -> dict:
    """Sample the joint space and the workspace of any robot and write the conditioning's distribution (module
    docstring).

    Parameters
    ----------
    robot : Robot
    out : str or Path
        Output folder.
    samples : int
        Joint configurations drawn (uniform within the arm's joint limits:
        :func:`flexbase.analysis.ik.sampling_ranges`).
    seed : int
        Seed of both draws.
    b_b_threshold : float
        pinv-vs switches its vibration suppression off while |1/det J_vs| exceeds it [1/(kg m^3) for paper-3r];
        ``scenario``'s when one is given.
    scenario : Scenario, optional
        A run of ``robot`` whose path is evaluated too; its start configuration is the workspace samples' q_ref.
    workspace : int
        Tip points drawn in the workspace (:func:`workspace_samples`; q_ref the middle of the joint ranges without
        ``scenario``).

    Returns
    -------
    dict
        What ``summary.json`` holds: the joint-space statistics at the top level, the workspace ones under
        ``workspace``, the run's under ``path``.
    """
    b_b_threshold = check_sampling(samples, workspace, seed, b_b_threshold)
    scenario = None if scenario is None else _on(robot, scenario)
    root = prepare_dir(out)
    ranges = sampling_ranges(joint_limits(robot).position)
    rng = np.random.default_rng(seed)
    Q = ranges[:, 0] + rng.random((samples, robot.n)) * (ranges[:, 1] - ranges[:, 0])
    det, smin = conditioning(robot, Q)
    threshold = b_b_threshold if scenario is None or scenario.b_b_threshold is None else scenario.b_b_threshold
    frame = pd.DataFrame(Q, columns=[f"q_{j + 1}" for j in range(robot.n)]).assign(det_jvs=det, sigma_min=smin)
    _write_csv(frame, root / "samples.csv")
    summary = {
        "robot": robot.name, "samples": samples, "seed": seed, "b_b_threshold": threshold,
        "square_jvs": robot.k == robot.n - robot.m,
        "joint_ranges": ranges.tolist(),
        "abs_det_jvs_quantiles": _quantiles(np.abs(det)),
        "sigma_min_quantiles": _quantiles(smin),
        "share_in_switched_off_band": float(np.mean(np.abs(det) < 1.0 / threshold)),
    }
    q_ref = scenario.q0 if scenario is not None else ranges.mean(axis=1)
    ws = workspace_samples(robot, q_ref, workspace, rng)
    ws["det_jvs"], ws["sigma_min"] = np.nan, np.nan
    reached = ws["reached"].to_numpy()
    if reached.any():
        ws.loc[reached, "det_jvs"], ws.loc[reached, "sigma_min"] = conditioning(
            robot, ws.loc[reached, [f"q_{j + 1}" for j in range(robot.n)]].to_numpy())
    _write_csv(ws, root / "workspace_samples.csv")
    ws_det = np.abs(ws.loc[reached, "det_jvs"].to_numpy())
    centre, _, radius = reach_of(robot)
    summary["workspace"] = {
        "samples": workspace, "reached": int(reached.sum()), "outside": int((~reached).sum()),
        "drawn_in": {"centre_m": centre[: ws.columns.get_loc("reached")].tolist(), "radius_m": radius},
        "q_ref_rad": np.asarray(q_ref).tolist(),
        **({"abs_det_jvs_quantiles": _quantiles(ws_det), "sigma_min_quantiles": _quantiles(ws.sigma_min[reached]),
            "share_in_switched_off_band": float(np.mean(ws_det < 1.0 / threshold))} if reached.any() else {}),
    }
    path = None
    if scenario is not None:
        result = simulate(scenario)
        path = np.abs(result.det_jvs)
        summary["path"] = {"scenario": scenario.name, "controller": scenario.controller, "status": result.status,
                           "share_in_switched_off_band": float(np.mean(path < 1.0 / threshold)),
                           "min_abs_det_jvs": float(path.min()),
                           "sign_changes_s": sign_changes(result.t, result.det_jvs)}
    write_json(root / "summary.json", summary)
    _distribution_figure(robot, det, smin, ws, threshold, path, root / "distribution.png")
    _workspace_samples_figure(robot, ws, threshold, root / "workspace.png")
    return summary


def _distribution_figure(robot, det, smin, ws, threshold, path, out: Path) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    tiny = 1e-300
    reached = ws["reached"].to_numpy()
    ws_det, ws_smin = np.abs(ws.det_jvs[reached].to_numpy()), ws.sigma_min[reached].to_numpy()
    logs = np.log10(np.abs(det) + tiny)
    bins = np.linspace(np.quantile(logs, 0.001), logs.max(), 60)
    axes[0].hist(logs, bins=bins, density=True, alpha=0.6, label="joint-space samples")
    if reached.any():
        axes[0].hist(np.log10(ws_det + tiny), bins=bins, density=True, alpha=0.5,
                     label=f"workspace samples (IK, {reached.sum()} of {len(ws)} reached)")
    if path is not None:
        axes[0].hist(np.log10(path + tiny), bins=bins, density=True, alpha=0.5, label="along the run's path")
    axes[0].axvline(np.log10(1.0 / threshold), color="k", ls="--", label=f"switched-off band |det| < 1/{threshold:g}")
    in_band = f"{100 * np.mean(np.abs(det) < 1 / threshold):.1f} % of joint-space samples"
    if reached.any():
        in_band += f", {100 * np.mean(ws_det < 1 / threshold):.1f} % of workspace samples"
    axes[0].set(
        xlabel="log10 |det J_vs|" + ("" if robot.k == robot.n - robot.m else " (volume of J_vs)"),
        ylabel="density",
        title=f"{Path(robot.name).name}, in the band:\n{in_band}",
    )
    axes[0].title.set_fontsize(9)
    axes[0].legend(fontsize=8)
    sbins = np.histogram_bin_edges(np.log10(smin + tiny), 60)
    axes[1].hist(np.log10(smin + tiny), bins=sbins, density=True, alpha=0.6, label="joint-space samples")
    if reached.any():
        axes[1].hist(np.log10(ws_smin + tiny), bins=sbins, density=True, alpha=0.5, label="workspace samples (IK)")
    axes[1].set(xlabel="log10 sigma_min(H_bm P)", ylabel="density", title="vibration-suppression conditioning")
    axes[1].legend(fontsize=8)
    with atomic(out) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def _workspace_samples_figure(robot, ws, threshold, out: Path) -> None:
    """log10 |det J_vs| at the workspace samples, projected on x-y (and x-z in space); grey: outside."""
    import matplotlib.pyplot as plt

    planes = [("x", "y")] if "z" not in ws else [("x", "y"), ("x", "z")]
    fig, axes = plt.subplots(1, len(planes), figsize=(5.6 * len(planes), 4.8), constrained_layout=True, squeeze=False)
    reached = ws["reached"].to_numpy()
    value = np.log10(np.abs(ws.det_jvs.to_numpy()) + 1e-300)
    for ax, (a, b) in zip(axes[0], planes):
        ax.scatter(ws[a][~reached], ws[b][~reached], c="0.8", s=8, lw=0, label="outside the workspace (no IK solution)")
        mesh = ax.scatter(ws[a][reached], ws[b][reached], c=value[reached], cmap="viridis", s=12, lw=0)
        ax.set(xlabel=f"{a} [m]", ylabel=f"{b} [m]", aspect="equal", title=f"tip points, projected on {a}-{b}")
        ax.legend(fontsize=8, loc="lower left")
    fig.colorbar(mesh, ax=axes[0, -1], label=f"log10 |det J_vs| (band below {np.log10(1.0 / threshold):g})")
    fig.suptitle(f"{Path(robot.name).name}: conditioning over the workspace (IK nearest q_ref, base at equilibrium)")
    with atomic(out) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
