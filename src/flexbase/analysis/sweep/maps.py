"""The sweep's maps: success and peak base deflection over the start points, one panel per controller, path,
duration (and z slice)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from ...results.store import atomic
from ...robots.reach import reach_of
from ...robots.schema import load_robot
from .plan import axes_of
from .table import rows_of

if TYPE_CHECKING:
    from .file import Sweep

#: Most z slices a map of a 3-D grid draws.
MAX_Z_SLICES = 5
#: Marker area of an explicit start point in the maps [pt^2] (grid points are drawn as cells instead).
POINT_MARKER_SIZE = 36.0


def _categories(sweep, frame, inside, i, T, c):
    """Per start point: 0 outside, 1 succeeded, 2 completed but missed a criterion, 3 diverged, 4 error or not run."""
    group = rows_of(frame, c, sweep.displacements[i], T)
    starts = zip(*(group[f"{a}0"] for a in axes_of(sweep)))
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


def map_figures(sweep: Sweep, frame: pd.DataFrame, inside: np.ndarray, share_list: list[dict], out: Path) -> None:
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

