"""Figures in the manner of the paper's Figs. 2 and 3, and controller comparisons."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..loop.metrics import off_intervals, translational  # noqa: E402
from .store import atomic  # noqa: E402

#: Most points a line of :func:`run_figure` draws: a longer series is drawn as the minimum and maximum of each of
#: MAX_LINE_POINTS / 2 equal spans (a pixel spans many samples, so the figure looks the same, and drawing it takes
#: little memory beside the run's own arrays, :meth:`flexbase.loop.scenario.Scenario.memory_estimate`).
MAX_LINE_POINTS = 100_000


def shown(y: np.ndarray) -> np.ndarray:
    """Indices of the samples of ``y`` (N,) a line draws, in time order: all of them up to :data:`MAX_LINE_POINTS`,
    else the first and last sample and each span's minimum and maximum."""
    n = len(y)
    if n <= MAX_LINE_POINTS:
        return np.arange(n)
    span = -(-n // (MAX_LINE_POINTS // 2))
    cut = n // span * span
    blocks = y[:cut].reshape(-1, span)
    starts = np.arange(0, cut, span)
    return np.unique(np.concatenate([starts + blocks.argmin(axis=1), starts + blocks.argmax(axis=1),
                                     np.arange(cut, n), [0, n - 1]]))


def _line(ax, t, y, *args, **kwargs) -> None:
    """``ax.plot(t, y, ...)`` of at most about :data:`MAX_LINE_POINTS` points (:func:`shown`)."""
    i = shown(y)
    ax.plot(t[i], y[i], *args, **kwargs)


def _shade_off(ax, result) -> None:
    for start, end in off_intervals(result.t, result.vs_active):
        if end - start < result.t[-1]:  # a controller that never suppresses gets no shading
            ax.axvspan(start, max(end, start + 2 * (result.t[1] - result.t[0])), color="tab:red", alpha=0.25, lw=0)


def run_figure(result, path: Path) -> None:
    """Six panels against time: tip path, base deflection, arm CoM acceleration, joint speeds, det J_vs, tip error.

    Intervals where vibration suppression is off are shaded red on the time panels.
    """
    t = result.t
    fig, axes = plt.subplots(3, 2, figsize=(11, 10), constrained_layout=True)
    title = f"{result.scenario} - {result.controller} - {result.plant} plant"
    if not result.completed:
        title += f"  [{result.message}]"
    fig.suptitle(title)
    ax = axes[0, 0]
    drawn = np.unique(np.r_[0 : len(t) : -(-len(t) // MAX_LINE_POINTS), len(t) - 1]) if len(t) else slice(None)
    ax.plot(result.tip_des[drawn, 0], result.tip_des[drawn, 1], "k--", lw=1.5, label="desired")
    ax.plot(result.tip[drawn, 0], result.tip[drawn, 1], "tab:blue", lw=1, label="actual")
    ax.set(xlabel="x [m]", ylabel="y [m]", title="(a) tip path")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend()
    panels = [
        (
            axes[0, 1],
            [(result.xi * 1e3, [f"xi_{j + 1}" for j in range(result.xi.shape[1])])],
            "base deflection [mm]",
            "(b) base deflection",
        ),
        (axes[1, 0], [(result.arm_com_acc[:, :2], ["x", "y"])], "[m/s$^2$]", "(c) arm CoM acceleration"),
        (
            axes[1, 1],
            [(result.dq, [f"dq_{j + 1}" for j in range(result.dq.shape[1])])],
            "[rad/s]",
            "(d) joint velocities",
        ),
        (
            axes[2, 0],
            [(result.det_jvs[:, None], ["det J_vs"])],
            "det J_vs",
            "(e) det J_vs (red: vibration suppression off)",
        ),
    ]
    for ax, series, ylabel, name in panels:
        for data, labels in series:
            for j, label in enumerate(labels):
                _line(ax, t, data[:, j], lw=1, label=label)
        ax.set(xlabel="t [s]", ylabel=ylabel, title=name)
        ax.legend(fontsize=8)
        _shade_off(ax, result)
    axes[2, 0].axhline(0.0, color="k", lw=0.5)
    ax = axes[2, 1]
    ax.set_yscale("log")  # as semilogy: the scale, then the line
    _line(ax, t, np.maximum(result.tip_err, 1e-12) * 1e3, lw=1)
    ax.set(xlabel="t [s]", ylabel="[mm]", title="(f) tip error")
    _shade_off(ax, result)
    for ax in axes.flat[1:]:
        ax.axvline(result.info.duration, color="grey", ls=":", lw=1)
        ax.grid(alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def comparison_figure(results, path: Path, title: str, vibration: bool = False) -> None:
    """Base deflection (norm of the translational part) of several runs on one axis [mm].

    ``vibration``: the deflection about the static equilibrium (``result.info.xi_eq``) instead,
    each run labelled with its controller and plant.
    """
    fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
    curve = lambda r: translational(r, about=r.info.xi_eq if vibration else None) * 1e3  # noqa: E731
    for r in results:
        label = (f"{r.controller}, {r.plant} plant" if vibration else r.controller) + (
            "" if r.completed else f" (diverged at {r.t[-1]:.2f} s: x)")
        line, = ax.plot(r.t, curve(r), lw=1, label=label)
        if not r.completed and len(r.t):
            ax.plot(r.t[-1], 0.0, "x", color=line.get_color(), ms=9, mew=2)
    finished = [curve(r).max() for r in results if r.completed and len(r.t)]
    if finished:  # keep the completed runs readable; a diverged one leaves the axis upwards
        ax.set_ylim(0.0, 1.4 * max(finished))
    ax.axvline(results[0].info.duration, color="grey", ls=":", lw=1, label="path ends")
    ax.set(
        xlabel="t [s]",
        ylabel="|base vibration| (about the equilibrium) [mm]" if vibration else "|base deflection| [mm]",
        title=title,
    )
    ax.grid(alpha=0.3)
    ax.legend()
    with atomic(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
