"""The closed loop: sampled control with a zero-order hold on the torque, and its result.

At every control sample ``t_i = i dt`` the controller reads the plant's
state, computes the reference tip acceleration (eq. 17), resolves the
redundancy (``ddq = L w + r``, see :mod:`flexbase.controllers.base`),
obtains the base acceleration (model-predicted: the algebraic loop between
the controller and the base row of eq. (1) solved exactly; or measured: the
last sample's plant value plus noise), and applies the inverse dynamics of
eq. (19).  The plant then integrates eq. (1) over one step with that torque
held.  For planar robots on the default plant every piece is compiled and
the whole loop runs in machine code; otherwise the same loop body runs as
Python around Pinocchio or MuJoCo.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .._jit import specialize
from ..controllers import controller_params, get_controller
from ..dynamics.pinocchio import build_pinocchio, pinocchio_terms, set_orientation_origin
from ..errors import FlexbaseError
from ..dynamics.linalg import exp3, inv_small, log3, mm, mv
from ..dynamics.planar import planar_params, planar_terms
from ..plants.mujoco_plant import make_mujoco_plant
from ..plants.pinocchio_plant import make_plant
from ..robots.urdf import prismatic_mask
from .scenario import Scenario
from ..controllers.trajectory import line

STATUS = {0: "ok", 1: "diverged", 2: "diverged", 3: "diverged"}
REASON = {1: "non-finite state", 2: "joint speed above the bound", 3: "non-finite torque from the controller"}


@njit(cache=True)
def position_error(pd, tip):
    """Task error (m,) of a position task: desired minus actual tip position [m]."""
    return pd - tip


@njit(cache=True)
def pose_error(pd, tip):
    """Task error (6,) of the pose task: position error [m], then the orientation error log3(R_d R^T) [rad].

    ``pd`` and ``tip`` hold the position and the rotation vector of the tip
    orientation relative to its start, psi = log3(R R0^T) (world frame; see
    :func:`flexbase.dynamics.pinocchio.pinocchio_terms`).
    """
    e = pd - tip
    e[3:] = log3(mm(exp3(pd[3:]), exp3(tip[3:]).T))
    return e


def task_error_of(m: int):
    """The task error function of a task of dimension ``m``: :func:`pose_error` for 6, else :func:`position_error`."""
    return pose_error if m == 6 else position_error


def _control(x, k, terms, elastic, ctrl_p, ref, kp, kv, ab_meas, measured, vb_noise):
    """Torque (n,) [N m], desired tip (m,), det J_vs, b_b and vs_on at state ``x``; ``resolve``, ``task_error`` are bound."""
    K_b, D_b, D_m = elastic
    M, nle, Jt, Jtdv, tip, com, Jc, Jcdv = terms
    nv = M.shape[0]
    xi = x[:k]
    v = x[nv:]
    vb = v[:k] + vb_noise
    dq = v[k:]
    H_b = M[:k, :k]
    H_bm = np.ascontiguousarray(M[:k, k:])
    H_m = M[k:, k:]
    J_b = Jt[:, :k]
    J = np.ascontiguousarray(Jt[:, k:])
    pd, vd, ad = ref
    a_ref = ad + kv * (vd - mv(Jt, v)) + kp * task_error(pd, tip)  # noqa: F821 (bound by specialize)
    L, r, det, b_b, on = resolve(J, H_bm, H_m, vb, dq, ctrl_p)  # noqa: F821 (bound by specialize)
    A = mv(L, a_ref - Jtdv) + r
    B = mm(L, J_b)
    if measured:
        ab = ab_meas
    else:
        ab = mv(inv_small(H_b - mm(H_bm, B)), -nle[:k] - mv(D_b, vb) - mv(K_b, xi) - mv(H_bm, A))
    ddq = A - mv(B, ab)
    tau = mv(H_m, ddq) + mv(H_bm.T, ab) + D_m * dq + nle[k:]
    return tau, pd, det, b_b, on


def _loop(i0, i1, dt, x, ab_meas, z, k, model_p, elastic, plant_p, ctrl_p, ref_p, kp, kv, measured, noise, tau_max, qd_max,
          X, ACC, TAU, TIP, TIPD, DIAG, COM, COMA):
    """Control samples i0 <= i < i1 (see :func:`make_loop`); terms_fn, plant_fn, control, ref_fn are bound."""
    nv = x.shape[0] // 2
    last = X.shape[0] - 1
    for i in range(i0, i1):
        t = i * dt
        terms = terms_fn(x, model_p)  # noqa: F821
        pd, vd, ad, z_next = ref_fn(t, z, terms, k, ref_p)  # noqa: F821
        tau, pd, det, b_b, on = control(x, k, terms, elastic, ctrl_p, (pd, vd, ad), kp, kv, ab_meas, measured, noise[i, k:])  # noqa: F821
        if not np.all(np.isfinite(tau)):
            return i, 3, x, ab_meas, z
        tau = np.minimum(np.maximum(tau, -tau_max), tau_max)
        x_next, acc = plant_fn(x, tau, dt, plant_p)  # noqa: F821
        X[i] = x
        ACC[i] = acc
        TAU[i] = tau
        TIP[i] = terms[4]
        TIPD[i] = pd
        DIAG[i, 0] = det
        DIAG[i, 1] = b_b
        DIAG[i, 2] = 1.0 if on else 0.0
        COM[i] = terms[5]
        COMA[i] = mv(terms[6], acc) + terms[7]
        ab_meas = acc[:k] + noise[i, :k]
        if i == last:
            return i + 1, 0, x, ab_meas, z
        if not np.all(np.isfinite(x_next)):
            return i + 1, 1, x, ab_meas, z
        if np.max(np.abs(x_next[nv + k :])) > qd_max:
            return i + 1, 2, x, ab_meas, z
        x = x_next
        z = z_next
    return i1, 0, x, ab_meas, z


def make_control(resolve, task_error, compiled: bool):
    """The sampled control law around one controller's ``resolve`` and a task's error (compiled or Python).

    ``task_error(p_des, tip) -> (m,)`` is :func:`position_error` or
    :func:`pose_error` (see :func:`task_error_of`).
    ``control(x, k, terms, elastic, ctrl_p, ref, kp, kv, ab_meas, measured,
    vb_noise) -> (tau (n,), p_des (m,), det_jvs, b_b, vs_on)``.
    """
    return specialize(_control, compiled, resolve=resolve, task_error=task_error)


def make_loop(terms_fn, plant_fn, resolve, task_error, ref_fn, compiled: bool):
    """The closed loop over given model, plant, controller, task error and reference functions.

    ``compiled`` makes it machine code (numba, cached on disk per
    combination); otherwise the same body runs as Python, e.g. around
    Pinocchio or MuJoCo.  The loop runs control samples ``i0 <= i < i1``,
    logging row i for each, and returns (rows done, status, x, ab_meas, z),
    z (2,) the reference's state (see :func:`flexbase.controllers.trajectory.line_reference`).
    Status: 0 ok, 1 non-finite state, 2 joint speed above ``qd_max``, 3
    non-finite torque.  ``noise`` (N, 2 k) holds the base-acceleration then
    base-velocity noise per sample.
    """
    control = make_control(resolve, task_error, compiled)
    return specialize(_loop, compiled, terms_fn=terms_fn, plant_fn=plant_fn, control=control, ref_fn=ref_fn)


@dataclass
class SimulationResult:
    """One closed-loop run.  Arrays are time-first: shape (N,) or (N, width).

    Attributes
    ----------
    t : (N,) time [s]
    xi, vb, ab : (N, k) base deflection [m or rad], velocity, acceleration
    q, dq : (N, n) joint angles [rad], velocities [rad/s]
    tau : (N, n) joint torques held over the following step [N m]
    tip, tip_des : (N, m) actual and desired tip position [m]
    tip_err : (N,) Euclidean norm of desired minus actual tip position [m]
    det_jvs : (N,) det J_vs
    b_b : (N,) vibration-suppression scalar applied [1/(kg m^3)]
    vs_active : (N,) 1 while the vibration-suppression term is on
    arm_com, arm_com_acc : (N, 3) centre of mass of the arm links and its acceleration, inertial [m, m/s^2]
    status : str
        ``ok`` or ``diverged``; ``message`` says why.
    """

    scenario: str
    controller: str
    plant: str
    t: np.ndarray
    xi: np.ndarray
    vb: np.ndarray
    ab: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    tip: np.ndarray
    tip_des: np.ndarray
    tip_err: np.ndarray
    det_jvs: np.ndarray
    b_b: np.ndarray
    vs_active: np.ndarray
    arm_com: np.ndarray
    arm_com_acc: np.ndarray
    status: str
    message: str
    wall_time_s: float
    params: dict = field(default_factory=dict)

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
        the tip orientation relative to its start (world frame) [rad].
        """
        cols = {"t": self.t}
        for label, arr in (("xi", self.xi), ("vb", self.vb), ("ab", self.ab), ("q", self.q), ("dq", self.dq), ("tau", self.tau)):
            for j in range(arr.shape[1]):
                cols[f"{label}_{j + 1}"] = arr[:, j]
        axes = "xyz"[: min(self.tip.shape[1], 3)]
        for j, a in enumerate(axes):
            cols[f"tip_{a}"] = self.tip[:, j]
        for j, a in enumerate(axes):
            cols[f"tip_des_{a}"] = self.tip_des[:, j]
        cols["tip_err"] = self.tip_err
        cols["det_jvs"] = self.det_jvs
        cols["b_b"] = self.b_b
        cols["vs_active"] = self.vs_active
        for label, arr in (("arm_com_", self.arm_com), ("arm_com_a", self.arm_com_acc)):
            for j, a in enumerate("xy"):
                cols[label + a] = arr[:, j]
        if len(axes) == 3:
            cols["arm_com_z"] = self.arm_com[:, 2]
            cols["arm_com_az"] = self.arm_com_acc[:, 2]
        for label, arr in (("tip_r", self.tip), ("tip_des_r", self.tip_des)):
            for j in range(3, arr.shape[1]):  # pose task
                cols[f"{label}{j - 2}"] = arr[:, j]
        return cols

    def to_pandas(self):
        """The time series as a :class:`pandas.DataFrame` with the CSV's columns."""
        import pandas as pd

        return pd.DataFrame(self.columns())

    def summary(self) -> dict:
        """The metrics of ``summary.json`` (SPEC section 5)."""
        from ..results.metrics import summarize

        return summarize(self)


def check_path(scenario: Scenario, p0: np.ndarray) -> None:
    """Raise a one-line error if the path leaves the reachable workspace (base at equilibrium).

    The tip must stay strictly between the chain's inner and outer reach
    around joint 1 (planar chains) or within the outer reach (other robots).
    """
    from ..robots.urdf import reach_of

    centre, inner, outer = reach_of(scenario.robot)
    s = np.linspace(0.0, 1.0, 201)
    pts = p0[None, :3] + s[:, None] * scenario.displacement[None, :3]
    dist = np.linalg.norm(pts - centre[None, : pts.shape[1]], axis=1)
    bad = np.flatnonzero((dist >= outer) | (dist <= inner))
    if bad.size:
        p = pts[bad[0]]
        raise FlexbaseError(
            f"path.displacement: the path leaves the reachable workspace at {np.round(p, 4).tolist()} m "
            f"(distance {dist[bad[0]]:.4f} m from joint 1; reachable: {inner:.4f} < r < {outer:.4f} m)"
        )


def _model(robot, compiled):
    if compiled and robot.compiled:
        return planar_terms, planar_params(robot), True
    return pinocchio_terms, build_pinocchio(robot), False


def simulate(scenario: Scenario, *, controller_robot=None, compiled: bool = True, progress=None) -> SimulationResult:
    """Run ``scenario`` in closed loop.

    Parameters
    ----------
    scenario : Scenario
    controller_robot : Robot, optional
        The model the controller believes in (defaults to the plant's robot;
        differ them to study model error).
    compiled : bool
        Use the compiled planar path where it applies (False: Pinocchio everywhere).
    progress : callable, optional
        Called as ``progress(t_done, t_total)`` after every simulated second.

    Returns
    -------
    SimulationResult
        Also when the run diverged (``status == "diverged"``): what was simulated.
    """
    robot = scenario.robot
    ctrl_robot = controller_robot or robot
    if ctrl_robot.k != robot.k or ctrl_robot.n != robot.n or ctrl_robot.task != robot.task:
        raise FlexbaseError("controller_robot: must have the plant robot's k, n and task")
    controller = get_controller(scenario.controller)
    terms_fn, model_p, model_compiled = _model(ctrl_robot, compiled)
    dt = scenario.dt
    if scenario.plant == "mujoco":
        plant_fn, plant_p = make_mujoco_plant(robot, dt, scenario.substeps)
        plant_compiled = False
    else:
        plant_fn, plant_p, plant_compiled = make_plant(robot, scenario.substeps, compiled)
    k, n, m = robot.k, robot.n, robot.m
    nv = k + n
    x = np.concatenate([scenario.xi0, scenario.q0, scenario.vb0, np.zeros(n)])
    if m == 6:  # the pose task's rotation vector is measured from the start orientation
        set_orientation_origin(model_p, x)
    p0 = np.asarray(terms_fn(x, model_p)[4], dtype=float)
    check_path(scenario, p0)
    steps = int(round(scenario.t_total / dt))
    N = steps + 1
    rng = np.random.default_rng(scenario.seed)
    noise = np.zeros((N, 2 * k))
    if scenario.accel_noise > 0:
        noise[:, :k] = rng.normal(0.0, scenario.accel_noise, (N, k))
    if scenario.velocity_noise > 0:
        noise[:, k:] = rng.normal(0.0, scenario.velocity_noise, (N, k))
    tau_max = np.full(n, np.inf) if scenario.torque_limit is None else scenario.torque_limit
    X = np.zeros((N, 2 * nv))
    ACC = np.zeros((N, nv))
    TAU = np.zeros((N, n))
    TIP = np.zeros((N, m))
    TIPD = np.zeros((N, m))
    DIAG = np.zeros((N, 3))
    COM = np.zeros((N, 3))
    COMA = np.zeros((N, 3))
    ref_fn, ref_p = getattr(controller, "reference", line)(p0, scenario.displacement, scenario.duration, dt)
    loop = make_loop(terms_fn, plant_fn, controller.resolve, task_error_of(m), ref_fn, model_compiled and plant_compiled)
    elastic = (np.ascontiguousarray(ctrl_robot.K_b), np.ascontiguousarray(ctrl_robot.D_b), ctrl_robot.D_m.copy())
    ctrl_p = controller_params(scenario.G_b, scenario.b_b_threshold)
    measured = scenario.base_acceleration == "measured"
    ab_meas = np.zeros(k)
    z = np.array([0.0, 1.0])  # the reference's virtual time [s] and its rate
    chunk = max(1, int(round(scenario.control_rate)))
    done, status = 0, 0
    wall = 0.0
    while done < N and status == 0:
        start = time.perf_counter()
        done, status, x, ab_meas, z = loop(
            done, min(N, done + chunk), dt, x, ab_meas, z, k, model_p, elastic, plant_p, ctrl_p, ref_p, scenario.kp, scenario.kv, measured, noise, tau_max, scenario.max_joint_speed,
            X, ACC, TAU, TIP, TIPD, DIAG, COM, COMA,
        )
        wall += time.perf_counter() - start
        if progress is not None:
            progress(min(max(done - 1, 0) * dt, scenario.t_total), scenario.t_total)  # time of the last sample done
    rows = slice(0, done)
    t = np.arange(done) * dt
    message = "" if status == 0 else f"{REASON[status]} after t = {t[-1] if done else 0.0:.4f} s"
    return SimulationResult(
        scenario=scenario.name,
        controller=scenario.controller,
        plant=scenario.plant,
        t=t,
        xi=X[rows, :k],
        vb=X[rows, nv : nv + k],
        ab=ACC[rows, :k],
        q=X[rows, k:nv],
        dq=X[rows, nv + k :],
        tau=TAU[rows],
        tip=TIP[rows],
        tip_des=TIPD[rows],
        tip_err=np.linalg.norm(TIPD[rows, : min(m, 3)] - TIP[rows, : min(m, 3)], axis=1),
        det_jvs=DIAG[rows, 0],
        b_b=DIAG[rows, 1],
        vs_active=DIAG[rows, 2],
        arm_com=COM[rows],
        arm_com_acc=COMA[rows],
        status=STATUS[status],
        message=message,
        wall_time_s=wall,
        params={"dt": dt, "k": k, "n": n, "m": m, "duration": scenario.duration, "t_total": scenario.t_total,
                "prismatic": prismatic_mask(robot).tolist(), "robot": robot.name,
                "path_start": p0[:m].tolist(), "path_displacement": scenario.displacement.tolist()},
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
