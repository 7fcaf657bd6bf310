"""Animations and stills of a run from its result folder (``flexbase animate``).

The arm is redrawn from ``timeseries.csv`` (joint angles and base
deflection per sample) with the robot named in ``summary.json`` (key
``robot``, written by :func:`flexbase.results.io.write_run`; older folders of shipped
scenarios are recognised by the scenario name).  The base deflection is
multiplied by a factor, shown in the title, so that millimetres are visible
next to a metre-long arm; the desired path (dashed) and the tip's trace are
drawn as they were, unexaggerated.  Robots with a 2-D task are drawn in the
x-y plane, others in a 3-D view.
"""

from __future__ import annotations

import logging
import shutil
import subprocess
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
from matplotlib import animation  # noqa: E402

from ..dynamics.pinocchio import build_pinocchio  # noqa: E402
from ..errors import FlexbaseError  # noqa: E402
from ..files import read_summary  # noqa: E402
from ..progress import Progress  # noqa: E402
from ..robots.build import prismatic_mask  # noqa: E402
from ..robots.reach import reach_of  # noqa: E402
from ..robots.schema import load_robot  # noqa: E402
from .io import atomic, increasing, numbers, read_csv  # noqa: E402
from .store import check_out  # noqa: E402

#: Exaggerated peak translational deflection, as a share of the arm's outer reach.
SHOWN_SHARE = 0.05
#: Largest exaggerated base rotation drawn [rad].
MAX_SHOWN_ROTATION = 0.2
#: Largest exaggerated peak translational deflection a chosen factor may draw, in arm reaches (beyond it the arm is a
#: speck beside its base's excursion, and large factors overflow the drawn positions).
MAX_SHOWN_REACHES = 10.0
#: Half-length of the bars that show the base frame's x and y axes [m].
BASE_BAR = 0.1


def _peaks(xi: np.ndarray, robot) -> tuple[float, float, float]:
    """The peak translation [m] and rotation [rad] of the base deflection ``xi`` (N, k), and the arm's outer reach
    [m] (1 where it is not known)."""
    prismatic = prismatic_mask(robot)
    trans = float(np.linalg.norm(xi[:, prismatic], axis=1).max()) if prismatic.any() else 0.0
    rot = float(np.abs(xi[:, ~prismatic]).max()) if (~prismatic).any() else 0.0
    reach = reach_of(robot)[2]
    return trans, rot, reach if np.isfinite(reach) else 1.0


def exaggeration(xi: np.ndarray, robot, share: float = SHOWN_SHARE) -> float:
    """A round factor (1, 2, 5, 10, 20, 50, ...) for the base deflection ``xi`` (N, k) [m or rad]: peak translation
    shown as at most ``share`` of the arm's reach, base rotations at most MAX_SHOWN_ROTATION; never below 1."""
    trans, rot, reach = _peaks(xi, robot)
    factor = share * reach / trans if trans > 0 else 1.0
    if rot > 0:
        factor = min(factor, MAX_SHOWN_ROTATION / rot)
    if factor <= 1.0:
        return 1.0
    decade = 10 ** np.floor(np.log10(factor))
    return float(decade * max(step for step in (1, 2, 5) if step <= factor / decade))


def check_exaggeration(factor, xi: np.ndarray, robot, field: str = "--exaggerate") -> float:
    """A factor the base deflection ``xi`` (N, k) is drawn multiplied by, checked: finite, > 0, and drawing the peak
    translation within :data:`MAX_SHOWN_REACHES` of the arm's reach and the peak rotation within half a turn.

    Raises
    ------
    FlexbaseError
        Naming ``field`` and the largest factor allowed.
    """
    factor = float(factor)
    if not (np.isfinite(factor) and factor > 0):
        raise FlexbaseError(f"{field}: must be a finite number > 0 (1 shows the true deflection), got {factor:g}")
    trans, rot, reach = _peaks(xi, robot)
    with np.errstate(divide="ignore", over="ignore"):
        largest = min(MAX_SHOWN_REACHES * reach / trans if trans > 0 else np.inf, np.pi / rot if rot > 0 else np.inf)
    if factor > largest:
        raise FlexbaseError(
            f"{field}: {factor:g} draws the base's peak deflection ({trans:.3g} m, {rot:.3g} rad) beyond "
            f"{MAX_SHOWN_REACHES:g} times the arm's reach ({reach:.3g} m) or half a turn; allowed: a number > 0 up to "
            f"{largest:.4g}"
        )
    return factor


def _robot_of(folder: Path, summary: dict):
    spec = summary.get("robot")
    if spec is None:
        from ..loop.scenario import builtin_scenarios, load_scenario

        if summary.get("scenario") not in builtin_scenarios():
            raise FlexbaseError(f"RESULT_DIR: {folder}/summary.json names no robot and {summary.get('scenario')!r} "
                                "is not a shipped scenario; re-run it with this version of flexbase")
        return load_scenario(summary["scenario"]).robot
    if not isinstance(spec, str):
        raise FlexbaseError(
            f"RESULT_DIR: {folder}/summary.json has robot = {spec!r}; allowed: a preset name or a robot TOML path"
        )
    return load_robot(spec)


def run_folder(folder: str | Path) -> Path:
    """``RESULT_DIR`` checked to be a folder (checked before an output inside it)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FlexbaseError(
            f"RESULT_DIR: {folder} does not exist or is not a folder (a folder written by flexbase run)"
        )
    return folder


def load_run(folder: str | Path):
    """The robot and the columns of a result folder.

    Returns
    -------
    robot : Robot
    cols : dict of str -> ndarray, shape (N,)
        The columns of ``timeseries.csv``.
    summary : dict
    """
    folder = run_folder(folder)
    for name in ("timeseries.csv", "summary.json"):
        if not (folder / name).is_file():
            raise FlexbaseError(f"RESULT_DIR: {folder} has no {name} (a folder written by flexbase run)")
    summary = read_summary(folder / "summary.json")
    robot = _robot_of(folder, summary)
    cols = _columns(folder / "timeseries.csv")
    k = sum(1 for c in cols if c.startswith("xi_"))
    n = sum(1 for c in cols if c.startswith("q_"))
    if (k, n) != (robot.k, robot.n):
        raise FlexbaseError(
            f"RESULT_DIR: the time series has k = {k}, n = {n} but robot {robot.name} has k = {robot.k}, n = {robot.n}"
        )
    return robot, cols, summary


def _columns(path: Path) -> dict:
    """The columns of a ``timeseries.csv``, checked: a header with ``t``, ``tip_*``, ``tip_des_*``, at least one row,
    every value a finite number (:func:`flexbase.results.io.numbers`), ``t`` increasing."""
    raw = read_csv(path, "RESULT_DIR")
    missing = [c for c in ("t", "tip_x", "tip_y", "tip_des_x", "tip_des_y") if c not in raw]
    if missing:
        raise FlexbaseError(
            f"RESULT_DIR: {path} has no column {missing[0]!r}; allowed: a timeseries.csv written by flexbase run"
        )
    cols = {name: numbers(values, name, f"RESULT_DIR: {path}") for name, values in raw.items()}
    if len(cols["t"]) < 1:
        raise FlexbaseError(f"RESULT_DIR: {path} has no rows")
    increasing(cols["t"], f"RESULT_DIR: {path}")
    return cols


class Scene:
    """Arm, base, path and trace of one run, drawable at any sample.

    Parameters
    ----------
    robot : Robot
    cols : dict
        Columns of ``timeseries.csv``.
    """

    def __init__(self, robot, cols):
        self.robot = robot
        self.pm = build_pinocchio(robot)
        self.t = cols["t"]
        k, n = robot.k, robot.n
        self.xi = np.column_stack([cols[f"xi_{j + 1}"] for j in range(k)])
        self.q = np.column_stack([cols[f"q_{j + 1}"] for j in range(n)])
        axes = "xyz" if "tip_z" in cols else "xy"
        self.tip = np.column_stack([cols[f"tip_{a}"] for a in axes])
        self.tip_des = np.column_stack([cols[f"tip_des_{a}"] for a in axes])
        self.dims = 2 if robot.task == "position-2d" else 3
        self.factor = exaggeration(self.xi, robot)

    def points(self, i: int):
        """Drawn points at sample ``i``, base deflection exaggerated.

        Returns
        -------
        arm : ndarray, shape (n + 1, 3)
            Arm joints then the tip [m].
        base : ndarray, shape (3,)
            Origin of the last base joint's frame (the mount) [m].
        rest : ndarray, shape (3,)
            The same with the base at equilibrium [m].
        bars : ndarray, shape (2, 2, 3)
            End points of the mount frame's x and y axis bars [m].
        """
        model, data = self.pm.model, self.pm.data
        k = self.robot.k
        pin.forwardKinematics(model, data, np.concatenate([self.factor * self.xi[i], self.q[i]]))
        pin.updateFramePlacements(model, data)
        arm = np.array(
            [data.oMi[j].translation for j in range(k + 1, model.njoints)] + [data.oMf[self.pm.tip_id].translation]
        )
        mount = data.oMi[k]
        base = mount.translation.copy()
        bars = np.array(
            [[base - BASE_BAR * mount.rotation[:, a], base + BASE_BAR * mount.rotation[:, a]] for a in range(2)]
        )
        pin.forwardKinematics(model, data, np.concatenate([np.zeros(k), self.q[i]]))
        rest = data.oMi[k].translation.copy()
        return arm, base, rest, bars

    def figure(self, title: str):
        """A figure and a function ``draw(i)`` that updates it to sample ``i``."""
        fig = plt.figure(figsize=(6.4, 5.6), dpi=90)
        ax = fig.add_subplot(projection="3d" if self.dims == 3 else None)
        d = self.dims
        ax.plot(*self.tip_des[:, :d].T, "k--", lw=1, label="desired path")
        trace, = ax.plot([], [], "tab:blue", lw=1.2, label="tip trace")
        arm_line, = ax.plot([], [], "o-", color="tab:orange", lw=3, ms=4, label="arm")
        bar_lines = [ax.plot([], [], "-", color="tab:green", lw=4)[0] for _ in range(2 if d == 3 else 1)]
        rest_mark, = ax.plot([], [], "s", mfc="none", mec="grey", ms=9, label="base at rest")
        base_mark, = ax.plot([], [], "s", color="tab:green", ms=8, label=f"base (deflection x {self.factor:g})")
        everything = np.vstack(
            [self.points(i)[0] for i in np.linspace(0, len(self.t) - 1, 12).astype(int)]
            + [self.tip_des[:, :d].reshape(-1, d) @ np.eye(d, 3)]
        )
        lo, hi = everything.min(axis=0) - 0.15, everything.max(axis=0) + 0.15
        centre, half = (lo + hi) / 2, (hi - lo).max() / 2
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        if d == 3:
            ax.set_zlim(centre[2] - half, centre[2] + half)
            ax.set_zlabel("z [m]")
            ax.set_box_aspect((1, 1, 1))
        else:
            ax.set_aspect("equal")
            ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7)
        heading = fig.suptitle(title, fontsize=9)

        def set_data(line, pts):
            line.set_data(pts[:, 0], pts[:, 1])
            if d == 3:
                line.set_3d_properties(pts[:, 2])

        def draw(i: int):
            arm, base, rest, bars = self.points(i)
            set_data(arm_line, arm)
            set_data(trace, self.tip[: i + 1])
            for line, bar in zip(bar_lines, bars):
                set_data(line, bar)
            set_data(base_mark, base[None])
            set_data(rest_mark, rest[None])
            heading.set_text(f"{title}   t = {self.t[i]:.2f} s")
            return [arm_line, trace, base_mark, rest_mark, *bar_lines]

        return fig, draw


def sample_indices(t: np.ndarray, fps: float, max_frames: int | None = None) -> np.ndarray:
    """Indices of the samples shown at ``fps`` frames per second of simulated time ``t`` (N,) [s], ends included.

    At most ``max_frames`` (if given) and never more than N; returns an increasing int array.
    """
    count = max(1, np.floor((t[-1] - t[0]) * fps) + 1)
    if max_frames is not None:
        count = min(max_frames, count)
    return np.unique(np.searchsorted(t, np.linspace(t[0], t[-1], int(count))).clip(0, len(t) - 1))


def _title(summary: dict, factor: float) -> str:
    names = f"{summary.get('scenario')} - {summary.get('controller')} - {summary.get('plant')}"
    return f"{names}  (base deflection x {factor:g})"


def still(folder: str | Path, at: float, out: str | Path) -> Path:
    """A PNG of the run at time ``at`` [s] (the sample nearest to it)."""
    run_folder(folder)  # RESULT_DIR first: the default --out is inside it
    out = check_out(out, "file", (".png",), "a still (--at)")
    robot, cols, summary = load_run(folder)
    t = cols["t"]
    if not t[0] <= at <= t[-1]:
        raise FlexbaseError(f"--at: must lie in the run's time span [{t[0]:g}, {t[-1]:g}] s, got {at:g}")
    scene = Scene(robot, cols)
    fig, draw = scene.figure(_title(summary, scene.factor))
    draw(int(np.argmin(np.abs(t - at))))
    with atomic(out) as tmp:
        fig.savefig(tmp)
    plt.close(fig)
    return out


def animate(
    folder: str | Path, out: str | Path, fps: float = 15.0, max_frames: int = 200, progress: bool = True
) -> tuple[Path, int]:
    """A GIF (Pillow) or MP4 (ffmpeg) of the run, one frame per 1/fps s of simulated time, at most ``max_frames``.

    ``progress`` writes the frames drawn to stderr (:class:`flexbase.progress.Progress`).

    Returns
    -------
    path : Path
    frames : int
        Number of frames written.
    """
    run_folder(folder)  # RESULT_DIR first: the default --out is inside it
    out = check_out(out, "file", (".gif", ".mp4"), "an animation")
    suffix = out.suffix.lower()
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise FlexbaseError("--out: .mp4 needs ffmpeg on PATH, which is not installed; allowed without it: .gif")
    robot, cols, summary = load_run(folder)
    scene = Scene(robot, cols)
    frames = sample_indices(scene.t, fps, max_frames)
    fig, draw = scene.figure(_title(summary, scene.factor))
    anim = animation.FuncAnimation(fig, draw, frames=frames, blit=False)
    writer = animation.PillowWriter(fps=fps) if suffix == ".gif" else animation.FFMpegWriter(fps=fps)
    bar = Progress(f"animate {out.name}", len(frames)) if progress else None
    log = logging.getLogger("matplotlib.animation")  # it logs ffmpeg's whole stderr when ffmpeg fails: said below
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        with atomic(out) as tmp:
            anim.save(tmp, writer=writer, progress_callback=(lambda i, n: bar.update(False)) if bar else None)
    except subprocess.CalledProcessError as exc:  # ffmpeg failed (a full disk): atomic() removed its partial file
        why = str(exc.stderr or "").strip().splitlines()
        raise FlexbaseError(f"--out: cannot write {out}: ffmpeg failed (exit status {exc.returncode})"
                            + (f": {why[-1]}" if why else "")) from None
    finally:
        log.setLevel(level)
        plt.close(fig)
    return out, len(frames)
