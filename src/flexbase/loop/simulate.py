"""The closed loop: sampled control with a zero-order hold on the torque, and its result.

At every control sample ``t_i = i dt`` the controller reads the plant's
state, computes the reference tip acceleration (eq. 17), resolves the
redundancy (``ddq = L w + r``, see :mod:`flexbase.controllers.base`),
obtains the base acceleration (model-predicted: the algebraic loop between
the controller and the base row of eq. (1) solved exactly; or measured: the
last sample's plant value plus noise), and applies the inverse dynamics of
eq. (19).  The plant then integrates eq. (1) over one step with that torque
held.  The robot's dynamics are compiled (:func:`flexbase.dynamics.model_for`),
so on the default plant the whole loop runs in machine code; on MuJoCo a
Python loop calls the compiled control step; with ``compiled=False`` the same
bodies run as Python around Pinocchio (the reference the tests compare with).
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from .._cache import CompileClock
from ..controllers import get_controller
from ..controllers.gain_rule import modes_at_start
from ..controllers.trajectory import line
from ..dynamics import model_for
from ..errors import FlexbaseError
from ..plants import make_plant
from ..robots.urdf import prismatic_mask
from ..structs import LoopConfig, LoopLog, LoopState, allocate_log
from .kernels import make_control_step, make_loop, task_error_of
from .scenario import Scenario

STATUS = {0: "ok", 1: "diverged", 2: "diverged", 3: "diverged"}
REASON = {1: "non-finite state", 2: "joint speed above the bound", 3: "non-finite torque from the controller"}


@dataclass
class SimulationResult:
    """One closed-loop run.  Arrays are time-first: shape (N,) or (N, width).

    Every signal of :class:`flexbase.structs.LoopLog` is an attribute of the
    same name (``r.t``, ``r.xi``, ``r.q``, ``r.tau``, ``r.det_jvs``, ...),
    plus ``tip_err`` (N,), the Euclidean norm of desired minus actual tip
    position [m].

    Attributes
    ----------
    scenario, controller, plant : str
        Names as given.
    signals : dict of str to ndarray
        The logged signals by name (what the attributes read).
    status : str
        ``ok``, ``diverged`` or ``interrupted``; ``message`` says why.
    wall_time_s : float
        Seconds spent in the simulation loop, compiling left out.
    compile_time_s : float
        Seconds numba spent compiling during the run (0 when every compiled function came from the cache).
    params : dict
        Sizes and settings the result files and figures need.
    """

    scenario: str
    controller: str
    plant: str
    signals: dict
    status: str
    message: str
    wall_time_s: float
    compile_time_s: float = 0.0
    params: dict = field(default_factory=dict)

    def __getattr__(self, name):
        signals = self.__dict__.get("signals")
        if signals is not None and name in signals:
            return signals[name]
        raise AttributeError(name)

    @property
    def completed(self) -> bool:
        """True when the whole simulated time ran without divergence."""
        return self.status == "ok"

    def columns(self) -> dict[str, np.ndarray]:
        """The columns of ``timeseries.csv``, name -> (N,) array.

        SPEC section 5's columns first and in its order (a 3-D or pose task
        adds ``tip_z`` after ``tip_y`` and ``tip_des_z`` after
        ``tip_des_y``), then the extra ones, after ``arm_com_ay``: for 3-D
        and pose tasks ``arm_com_z, arm_com_az``; for the pose task then
        ``tip_r1..tip_r3, tip_des_r1..tip_des_r3``, the rotation vector of
        the tip orientation relative to its start (world frame) [rad]; then
        any further logged signal as ``<name>_1..`` (or ``<name>``).
        """
        cols = {"t": self.t}
        for label in ("xi", "vb", "ab", "q", "dq", "tau"):
            arr = self.signals[label]
            for j in range(arr.shape[1]):
                cols[f"{label}_{j + 1}"] = arr[:, j]
        axes = "xyz"[: min(self.tip.shape[1], 3)]
        for j, a in enumerate(axes):
            cols[f"tip_{a}"] = self.tip[:, j]
        for j, a in enumerate(axes):
            cols[f"tip_des_{a}"] = self.tip_des[:, j]
        for label in ("tip_err", "det_jvs", "b_b", "vs_active"):
            cols[label] = self.signals[label]
        for label, arr in (("arm_com_", self.arm_com), ("arm_com_a", self.arm_com_acc)):
            for j, a in enumerate("xy"):
                cols[label + a] = arr[:, j]
        if len(axes) == 3:
            cols["arm_com_z"] = self.arm_com[:, 2]
            cols["arm_com_az"] = self.arm_com_acc[:, 2]
        for label, arr in (("tip_r", self.tip), ("tip_des_r", self.tip_des)):
            for j in range(3, arr.shape[1]):  # pose task
                cols[f"{label}{j - 2}"] = arr[:, j]
        for label in LoopLog._fields:
            if label not in _SPEC_SIGNALS:
                arr = self.signals[label]
                if arr.ndim == 1:
                    cols[label] = arr
                else:
                    for j in range(arr.shape[1]):
                        cols[f"{label}_{j + 1}"] = arr[:, j]
        return cols

    def to_pandas(self):
        """The time series as a :class:`pandas.DataFrame` with the CSV's columns."""
        import pandas as pd

        return pd.DataFrame(self.columns())

    def summary(self) -> dict:
        """The metrics of ``summary.json`` (SPEC section 5)."""
        from ..results.metrics import summarize

        return summarize(self)


#: The logged signals that SPEC section 5 places in its own column order.
_SPEC_SIGNALS = (
    "t",
    "xi",
    "vb",
    "ab",
    "q",
    "dq",
    "tau",
    "tip",
    "tip_des",
    "det_jvs",
    "b_b",
    "vs_active",
    "arm_com",
    "arm_com_acc",
)


def check_path(scenario: Scenario, p0: np.ndarray) -> None:
    """Raise a one-line error if the start or the path leaves the reachable workspace.

    The reach is :func:`flexbase.robots.urdf.reach_of`'s, about the first arm
    joint.  The start tip ``p0`` (the base at the start's deflection xi0, under
    gravity its static equilibrium) must lie within the outer reach about that
    joint with the base undeflected: a static deflection that carries it
    beyond is refused with a message about the mount.  The path is checked
    about the first arm joint where the start's base holds it: every point
    strictly between the inner and outer reach (planar chains) or within the
    outer reach (other robots).
    """
    import pinocchio as pin

    from ..dynamics.pinocchio import build_pinocchio
    from ..robots.urdf import reach_of

    robot = scenario.robot
    centre, inner, outer = reach_of(robot)
    pm = build_pinocchio(robot)
    d = len(p0)

    def joint_and_tip(xi):
        """The first arm joint's position and the tip's (d,) [m] with the base at ``xi``, the arm at initial.q."""
        pin.framesForwardKinematics(pm.model, pm.data, np.concatenate([xi, scenario.q0]))
        return pm.data.oMi[pm.arm_root].translation[:d].copy(), pm.data.oMf[pm.tip_id].translation[:d].copy()

    start = float(np.linalg.norm(p0 - centre[:d]))
    if np.any(scenario.xi0 != 0) and not inner < start < outer:
        rest = float(np.linalg.norm(joint_and_tip(np.zeros(robot.k))[1] - centre[:d]))
        if inner < rest < outer:
            field = "initial.xi" if scenario.xi0_given else "mount.stiffness" if robot.mount else "base.stiffness"
            what = "the given base deflection" if scenario.xi0_given else "the base's static deflection under gravity"
            raise FlexbaseError(
                f"{field}: {what}, xi = {np.round(scenario.xi0, 4).tolist()} m or rad (stiffness "
                f"{np.round(np.diag(robot.K_b), 6).tolist()}), carries the start tip {start:.4f} m from the arm's "
                f"first joint at rest, out of the arm's reach ({inner:.4f} < r < {outer:.4f} m; with the base "
                f"undeflected the tip is {rest:.4f} m from it); allowed: a stiffer mount, or an initial.q whose tip "
                "is nearer the arm's base"
            )
    joint = joint_and_tip(scenario.xi0)[0]
    s = np.linspace(0.0, 1.0, 201)
    pts = p0[None, :3] + s[:, None] * scenario.displacement[None, :3]
    dist = np.linalg.norm(pts - joint[None, : pts.shape[1]], axis=1)
    bad = np.flatnonzero((dist >= outer) | (dist <= inner))
    if bad.size:
        p = pts[bad[0]]
        raise FlexbaseError(
            f"path.displacement: the path leaves the reachable workspace at {np.round(p, 4).tolist()} m "
            f"(distance {dist[bad[0]]:.4f} m from joint 1 at the start; reachable: {inner:.4f} < r < {outer:.4f} m)"
        )


def loop_config(scenario: Scenario, robot, noise: np.ndarray | None = None) -> LoopConfig:
    """The :class:`~flexbase.structs.LoopConfig` of ``scenario`` with the controller believing in ``robot``."""
    n = robot.n
    tau_max = np.full(n, np.inf) if scenario.torque_limit is None else np.asarray(scenario.torque_limit, dtype=float)
    return LoopConfig(
        dt=scenario.dt,
        k=robot.k,
        kp=scenario.kp,
        kv=scenario.kv,
        K_b=np.ascontiguousarray(robot.K_b),
        D_b=np.ascontiguousarray(robot.D_b),
        D_m=robot.D_m.copy(),
        tau_max=tau_max,
        qd_max=float(scenario.max_joint_speed),
        measured=scenario.base_acceleration == "measured",
        noise=np.zeros((1, 2 * robot.k)) if noise is None else noise,
        samples=scenario.steps + 1,
        log_stride=scenario.log_stride,
    )


def _noise(scenario: Scenario, N: int, k: int) -> np.ndarray:
    """Seeded sensor noise (N, 2 k): base acceleration, then base velocity; one zero row (1, 2 k) without noise."""
    rng = np.random.default_rng(scenario.seed)
    if scenario.accel_noise == 0 and scenario.velocity_noise == 0:
        return np.zeros((1, 2 * k))
    noise = np.zeros((N, 2 * k))
    if scenario.accel_noise > 0:
        noise[:, :k] = rng.normal(0.0, scenario.accel_noise, (N, k))
    if scenario.velocity_noise > 0:
        noise[:, k:] = rng.normal(0.0, scenario.velocity_noise, (N, k))
    return noise


def control_law(scenario: Scenario, model, p0: np.ndarray, robot=None):
    """The compiled (where the model is) control step of ``scenario`` on ``model``, its reference and its parameters.

    ``robot`` is the robot ``model`` is of (default: the scenario's): the gain
    rule and a reference that shapes the path read its base modes at the start
    (:func:`flexbase.controllers.gain_rule.modes_at_start`).

    Returns
    -------
    control_step : callable
        See :func:`make_control_step`.
    ref_p : tuple
        The reference's parameters (start ``p0`` (m,), the path, ...).
    ctrl_p : ControlParams
    """
    robot = robot or scenario.robot
    x0 = np.concatenate([scenario.xi0, scenario.q0, scenario.vb0, np.zeros(robot.n)])
    modes = modes_at_start(model, x0, robot.K_b, robot.D_b, robot.k)
    controller = get_controller(scenario.controller)
    ref_fn, ref_p = getattr(controller, "reference", line)(
        p0, scenario.displacement, scenario.duration, scenario.dt, modes
    )
    step = make_control_step(model.terms, controller.resolve, task_error_of(len(p0)), ref_fn, model.compiled)
    return step, ref_p, scenario.control_params(modes)


class _Interrupt:
    """Within ``with _Interrupt() as flag``: Ctrl-C (SIGINT) sets ``flag.raised`` instead of raising (main thread
    only)."""

    def __enter__(self):
        self.raised = False
        self._old = None
        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum, frame):
        self.raised = True

    def __exit__(self, *exc):
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
        return False


def simulate(
    scenario: Scenario, *, controller_robot=None, compiled: bool = True, progress=None, max_memory: float | None = None
) -> SimulationResult:
    """Run ``scenario`` in closed loop.

    Parameters
    ----------
    scenario : Scenario
    controller_robot : Robot, optional
        The model the controller believes in (defaults to the plant's robot;
        differ them to study model error).
    compiled : bool
        Use the compiled dynamics where they exist (False: Pinocchio and Python everywhere).
    progress : callable, optional
        Called as ``progress(t_done, t_total)`` after every simulated second.
    max_memory : float, optional
        Memory budget of the run [bytes], checked before anything is
        allocated (:meth:`Scenario.check_memory`; default a share of the RAM).

    Returns
    -------
    SimulationResult
        Also when the run diverged (``status == "diverged"``) or was
        interrupted by Ctrl-C (``status == "interrupted"``): what was simulated.

    Examples
    --------
    A short run: the tip of ``paper-3r`` 0.1 m in -x in 0.5 s, no settling time; one row per
    control sample (1 kHz) and the tip at the end of the line, 0.1 m from where it started.

    >>> scenario = flexbase.load_scenario("paper-fast").replace(displacement=[-0.1, 0.0], duration=0.5, settle=0.0)
    >>> result = flexbase.simulate(scenario)
    >>> result.completed, result.t.shape, result.xi.shape, result.q.shape
    (True, (501,), (501, 1), (501, 3))
    >>> bool(abs(result.tip[-1, 0] - result.tip[0, 0] + 0.1) < 1e-5)
    True
    """
    scenario.check_memory(max_memory)
    robot = scenario.robot
    ctrl_robot = controller_robot or robot
    if ctrl_robot.k != robot.k or ctrl_robot.n != robot.n or ctrl_robot.task != robot.task:
        raise FlexbaseError("controller_robot: must have the plant robot's k, n and task")
    with CompileClock() as clock:  # numba compiling in first calls: kept apart from the loop time
        return _simulate(scenario, ctrl_robot, compiled, progress, clock)


def _simulate(scenario: Scenario, ctrl_robot, compiled: bool, progress, clock: CompileClock) -> SimulationResult:
    """:func:`simulate` after its checks; ``clock`` counts the compile time."""
    robot = scenario.robot
    model = model_for(ctrl_robot, compiled)
    dt = scenario.dt
    plant = make_plant(scenario.plant, robot, dt, scenario.substeps, compiled)
    k, n, m = robot.k, robot.n, robot.m
    x = np.concatenate([scenario.xi0, scenario.q0, scenario.vb0, np.zeros(n)])
    if m == 6:  # the pose task's rotation vector is measured from the start orientation
        from ..dynamics.pinocchio import set_orientation_origin

        set_orientation_origin(model.pinocchio, x)
    p0 = np.asarray(model.terms(x, model.params).tip, dtype=float)
    check_path(scenario, p0)
    N = scenario.steps + 1
    cfg = loop_config(scenario, ctrl_robot, _noise(scenario, N, k))
    log = allocate_log(scenario.log_rows, k, n, m)
    step, ref_p, ctrl_p = control_law(scenario, model, p0, ctrl_robot)
    loop = make_loop(step, plant.step, model.compiled and plant.compiled)
    state = LoopState(x, np.zeros(k), np.array([0.0, 1.0]))  # reference state: virtual time [s] and its rate
    chunk = max(1, int(round(scenario.control_rate)))
    done, status = 0, 0
    wall = 0.0
    with _Interrupt() as interrupt:
        while done < N and status == 0 and not interrupt.raised:
            start, compiling = time.perf_counter(), clock.seconds
            done, status, state = loop(
                done, min(N, done + chunk), state, cfg, model.params, plant.params, ctrl_p, ref_p, log
            )
            wall += time.perf_counter() - start - (clock.seconds - compiling)
            if progress is not None:
                progress(min(max(done - 1, 0) * dt, scenario.t_total), scenario.t_total)  # time of the last sample done
    rows = -(-done // scenario.log_stride)  # the logged samples among the first ``done``
    signals = {name: arr[:rows] for name, arr in log._asdict().items()}
    signals["tip_err"] = np.linalg.norm(signals["tip_des"][:, : min(m, 3)] - signals["tip"][:, : min(m, 3)], axis=1)
    t_last = max(done - 1, 0) * dt
    if interrupt.raised and status == 0 and done < N:
        name, message = "interrupted", f"interrupted by the user after t = {t_last:.4f} s"
    else:
        name, message = STATUS[status], ("" if status == 0 else f"{REASON[status]} after t = {t_last:.4f} s")
    return SimulationResult(
        scenario=scenario.name,
        controller=scenario.controller,
        plant=scenario.plant,
        signals=signals,
        status=name,
        message=message,
        wall_time_s=wall,
        compile_time_s=clock.seconds,
        params={
            "dt": dt,
            "k": k,
            "n": n,
            "m": m,
            "duration": scenario.duration,
            "t_total": scenario.t_total,
            "prismatic": prismatic_mask(robot).tolist(),
            "robot": robot.name,
            "xi_eq": scenario.xi_eq.tolist(),
            "locked_joints": dict(robot.locked),
            "path_start": p0[:m].tolist(),
            "path_displacement": scenario.displacement.tolist(),
            "g_b": ctrl_p.G_b.tolist(),
            "controller_gains": ctrl_p.gains.tolist(),
        },
    )


def print_progress(label: str, stream=None):
    """A progress callback writing ``label: t / T s simulated`` to ``stream`` (default stderr).

    On a terminal the line is rewritten in place; elsewhere only the final
    line is written, so logs stay short.
    """
    stream = stream or sys.stderr
    live = stream.isatty()

    def report(t_done: float, t_total: float) -> None:
        final = t_done >= t_total
        if live or final:
            stream.write(f"\r{label}: {t_done:6.2f} / {t_total:.2f} s simulated" + ("\n" if final else ""))
            stream.flush()

    return report
