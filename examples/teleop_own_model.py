"""Teleoperation-like: a reference from outside, one sample at a time, closed on your own MuJoCo model.

An "operator" moves the tip of the paper's planar 3R arm (the hand-written MJCF of
examples/mujoco_own_model.py: a base sliding along x on a 500 N/m spring) with a smooth random
motion: seeded Gaussian set-points, held 0.25 s each, through a critically damped third-order filter
(bandwidth 4 rad/s), so the target's position, velocity and acceleration are continuous; a smooth
window brings it in from the start and back to it at rest.  A ``flexbase.Controller`` built without a
path gets that target at every millisecond (``step(..., target=(p, v, a))``) and its torques are held
over MuJoCo's RK4 step.

The same reference written as a ``trajectory`` file (t, p, v, a columns) and run through
``Controller.from_scenario`` gives the same run (tests/loop/test_controller_object.py).

Run: ``python examples/teleop_own_model.py`` (prints the tip's tracking error and the peak base deflection).
"""

import sys
from pathlib import Path

import mujoco
import numpy as np

import flexbase

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mujoco_own_model import MJCF  # noqa: E402  (the hand-written model)

Q0 = np.array([0.0, 0.5, 0.5])
DT = 1e-3


def operator(p0, duration: float, seed: int = 0, spread: float = 0.04, omega: float = 4.0, hold: float = 0.25):
    """The operator's target at every control sample: times (N,) [s] and p, v, a (N, 2) each [m, m/s, m/s^2].

    A critically damped filter (pole -omega, threefold) driven by set-points drawn from N(0, spread^2) per axis,
    held ``hold`` s each (``numpy.random.default_rng(seed)``), integrated exactly per sample with the jerk
    held; the displacement d(t) is windowed, p = p0 + w(t) d(t), by w rising over the first second and
    falling over the last with the quintic 10 s^3 - 15 s^4 + 6 s^5, so the target starts and ends at p0 at rest.
    """
    rng = np.random.default_rng(seed)
    steps = int(round(duration / DT)) + 1
    t = np.arange(steps) * DT
    goal = rng.normal(0.0, spread, size=(int(np.ceil(duration / hold)) + 1, 2))
    x = np.zeros((3, 2))  # d, d', d''
    d = np.zeros((steps, 3, 2))
    for i in range(steps):
        d[i] = x
        jerk = omega**3 * (goal[int(t[i] / hold)] - x[0]) - 3 * omega**2 * x[1] - 3 * omega * x[2]
        x = x + DT * np.array([x[1] + DT / 2 * x[2] + DT**2 / 6 * jerk, x[2] + DT / 2 * jerk, jerk])
    w = np.ones((steps, 3))  # window and its two time derivatives
    w[:, 1:] = 0.0
    for edge, sign in ((t, 1.0), (duration - t, -1.0)):
        s = np.clip(edge, 0.0, 1.0)
        inside = edge < 1.0
        w[inside, 0] = (10 * s**3 - 15 * s**4 + 6 * s**5)[inside]
        w[inside, 1] = sign * (30 * s**2 - 60 * s**3 + 30 * s**4)[inside]
        w[inside, 2] = (60 * s - 180 * s**2 + 120 * s**3)[inside]
    p = p0 + w[:, :1] * d[:, 0]
    v = w[:, 1:2] * d[:, 0] + w[:, :1] * d[:, 1]
    a = w[:, 2:3] * d[:, 0] + 2 * w[:, 1:2] * d[:, 1] + w[:, :1] * d[:, 2]
    return t, p, v, a


def closed_loop(ctrl, steps: int, targets=None) -> dict:
    """``steps`` control samples of ``ctrl`` on the hand-written model from Q0 at rest; ``targets`` (p, v, a)
    arrays (steps, 2) each give the step's target (None: the controller's own path).

    Returns ``t`` (N,) [s], ``xi`` (N,) [m], ``tip`` (N, 2) [m], ``tau`` (N, 3) [N m].
    """
    model = mujoco.MjModel.from_xml_string(MJCF)
    data = mujoco.MjData(model)
    data.qpos[1:] = Q0
    site = model.site("tip").id
    out = {"t": np.arange(steps) * DT, "xi": np.zeros(steps), "tip": np.zeros((steps, 2)), "tau": np.zeros((steps, 3))}
    for i in range(steps):
        mujoco.mj_forward(model, data)
        out["xi"][i], out["tip"][i] = data.qpos[0], data.site_xpos[site][:2]
        target = None if targets is None else (targets[0][i], targets[1][i], targets[2][i])
        out["tau"][i] = ctrl.step(i * DT, data.qpos[:1], data.qpos[1:], data.qvel[:1], data.qvel[1:], target=target)
        data.qfrc_applied[1:] = out["tau"][i]
        mujoco.mj_step(model, data)
    return out


def start_tip() -> np.ndarray:
    """The tip at Q0 on the hand-written model [m]."""
    model = mujoco.MjModel.from_xml_string(MJCF)
    data = mujoco.MjData(model)
    data.qpos[1:] = Q0
    mujoco.mj_forward(model, data)
    return data.site_xpos[model.site("tip").id][:2].copy()


def run(duration: float = 6.0, seed: int = 0, controller: str = "pinv-bvs-sd-zvd") -> dict:
    """The operator's motion tracked by ``controller`` (built without a path) on the hand-written model.

    Returns :func:`closed_loop`'s dict plus ``target`` (p, v, a) and the max tip error ``max_tip_error_m``.
    """
    robot = flexbase.load_scenario("paper-slow").robot
    ctrl = flexbase.Controller(robot, controller, q0=Q0)
    _, p, v, a = operator(start_tip(), duration, seed)
    out = closed_loop(ctrl, len(p), (p, v, a))
    out["target"] = (p, v, a)
    out["max_tip_error_m"] = float(np.linalg.norm(out["tip"] - p, axis=1).max())
    return out


if __name__ == "__main__":
    out = run()
    p = out["target"][0]
    print(f"operator's motion: {np.ptp(p[:, 0]) * 1e3:.1f} x {np.ptp(p[:, 1]) * 1e3:.1f} mm; max tip error "
          f"{out['max_tip_error_m'] * 1e3:.4f} mm; peak base deflection {np.abs(out['xi']).max() * 1e3:.4f} mm")
