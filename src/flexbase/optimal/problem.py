"""The optimal-control problem of SPEC section 9 as a Crocoddyl shooting problem on flexbase's Pinocchio model.

Dynamics: eq. (1) with the base as passive coordinates, exactly what the plant integrates
(:func:`flexbase.dynamics.pinocchio.pinocchio_forward`: Pinocchio's ABA of the generalized force
``[-K_b xi - D_b v_b; tau - D_m dq]``, :class:`Dynamics`), stepped over each node's interval by classical
RK4 with the torque held (the plant's integrator and hold, :func:`rk4_step`): one step on a grid of the
control step, on a coarser grid as many substeps as the fastest mode needs (:func:`substeps_for`).

Cost of node i at time t_i = i dt (:class:`Weights`), dt times

    l(x, tau) = 1/2 w_tip |e(x, t_i)|^2 + w_E E(x) + 1/2 w_tau |tau - g_m(x)|^2,

with e the task error of the tip against the reference p_d(t_i) (the position error p_d - p [m]; for the
pose task also the orientation error log3(R_d R^T) [rad], as the loop measures it), E the base's
vibration energy about the static equilibrium of the current configuration
(:mod:`flexbase.optimal.energy`: SPEC section 9's 1/2 v_b^T H_b v_b + 1/2 dxi^T K_b dxi wherever gravity's
load on the base does not change with the configuration) and g_m the arm rows of the generalized gravity
(the torque cost is on what the arm does beyond holding itself up; zero without gravity);
w_E = 1 along the path and ``Weights.settle`` once the reference rests (:func:`path_end`); at the last
node the same without the torque, times ``Weights.terminal`` [s] instead of dt.  A node's
cost is taken at the node's state, where its reference is exact: a coarse grid does not bias the
tracking.  The joint torque limits, when there are any, bound tau (box-FDDP).

Only Crocoddyl's core is used (its solvers, :class:`crocoddyl.ShootingProblem`, a
:class:`crocoddyl.StateVector` state: every joint of flexbase's models has one coordinate); every
multibody quantity comes from Pinocchio's own Python API.  (Crocoddyl's multibody models are compiled
against another Pinocchio release than the locked one: its frame residuals read a ``pin`` 4.1 model's
data wrongly and crash.)
"""

from __future__ import annotations

from typing import NamedTuple

import crocoddyl
import numpy as np
import pinocchio as pin

from .._jit import jit
from ..dynamics.pinocchio import PinocchioModel, pinocchio_forward
from .energy import VibrationEnergy, add_energy_derivatives, energy


class Weights(NamedTuple):
    """The weights of the cost (module docstring).

    Attributes
    ----------
    tip : float
        w_tip [N/m = J/m^2]: a tip error e costs as much as a spring of this stiffness stretched by e
        (the pose task's orientation error in rad counts as m).
    torque : float
        w_tau [J/(N m)^2], on the torque about gravity tau - g_m.
    terminal : float
        Duration the last node's cost stands for [s].
    settle : float
        How many times the vibration energy counts once the reference is at rest (after the path) [-]:
        the residual vibration the benchmark judges holds little energy next to the path's (1 = the plain sum).
    """

    tip: float
    torque: float
    terminal: float
    settle: float = 1.0


class Dynamics:
    """Eq. (1) of a Pinocchio model, ``ddq = a(x, tau)``, and its derivatives.

    ``a`` is :func:`~flexbase.dynamics.pinocchio.pinocchio_forward`: ABA of the generalized force
    ``f = B_x x + B_u tau``, whose base rows are -K_b xi - D_b v_b and arm rows tau - D_m dq (the
    actuation of the passive base: linear, constant derivatives ``B_x`` (nv, 2 nv), ``B_u`` (nv, n)).
    By the chain rule ``a_x = [da/dq, da/dv]|_f + M^-1 B_x`` and ``a_u = M^-1 B_u``, with Pinocchio's
    ABA derivatives at fixed f.
    """

    def __init__(self, pm: PinocchioModel):
        k, n = pm.k, pm.n
        nv = k + n
        self.pm, self.k, self.n, self.nv = pm, k, n, nv
        self.data = pm.model.createData()
        self.B_x = np.zeros((nv, 2 * nv))
        self.B_x[:k, :k] = -pm.K_b
        self.B_x[:k, nv : nv + k] = -pm.D_b
        self.B_x[k:, nv + k :] = -np.diag(pm.D_m)
        self.B_u = np.zeros((nv, n))
        self.B_u[k:] = np.eye(n)

    def acceleration(self, x: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Accelerations (nv,) [m/s^2, rad/s^2] at state ``x`` (2 nv,) under arm torques ``tau`` (n,) [N m]."""
        return pinocchio_forward(x, tau, self.pm)

    def derivatives(self, x: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The accelerations (nv,) and their derivatives ``a_x`` (nv, 2 nv) and ``a_u`` (nv, n)."""
        nv = self.nv
        da_dq, da_dv, Minv = pin.computeABADerivatives(self.pm.model, self.data, x[:nv], x[nv:],
                                                       self.B_x @ x + self.B_u @ tau)
        a_x = Minv @ self.B_x
        a_x[:, :nv] += da_dq
        a_x[:, nv:] += da_dv
        return self.data.ddq.copy(), a_x, Minv @ self.B_u


#: Classical RK4: the weights of the stages' slopes and the offsets (shares of the step) of the next stage.
_RK4_WEIGHTS, _RK4_NEXT = np.array([1.0, 2.0, 2.0, 1.0]), np.array([0.5, 0.5, 1.0, 0.0])


@jit
def _rk4_stage(s, h, x, y, a, B_x, bu, f, x_next):
    """Stage ``s`` of an RK4 step of ``h`` [s] from ``x``, at the stage state ``y`` with its accelerations ``a``.

    Adds the stage's slope to ``x_next``; for s < 3 moves ``y`` to the next stage's state and sets ``f``
    to its generalized force ``B_x y + bu`` (``bu = B_u tau``).
    """
    size = x.shape[0]
    nv = size // 2
    slope = np.empty(size)
    for j in range(nv):
        slope[j] = y[nv + j]
        slope[nv + j] = a[j]
    w = _RK4_WEIGHTS[s] * h / 6.0
    c = _RK4_NEXT[s] * h
    for j in range(size):
        x_next[j] += w * slope[j]
        y[j] = x[j] + c * slope[j]
    for i in range(nv):
        acc = bu[i]
        for j in range(size):
            acc += B_x[i, j] * y[j]
        f[i] = acc


@jit
def _rk4_stage_jacobians(s, h, da_dq, da_dv, Minv, B_x, B_u, dy_dx, dy_du, Fx, Fu):
    """The chain rule of stage ``s``: adds its slope's derivatives to ``Fx`` (2 nv, 2 nv), ``Fu`` (2 nv, n).

    With A = [da_dq, da_dv] + Minv B_x and G = Minv B_u the derivatives of the accelerations at the stage
    state y, whose derivatives are ``dy_dx``, ``dy_du``: d slope = [dy[nv:]; A dy (+ G)].  Then for
    s < 3 ``dy_dx``, ``dy_du`` become the next stage state's: I + c h d slope / dx, c h d slope / du.
    """
    size = dy_dx.shape[0]
    nv = size // 2
    n = dy_du.shape[1]
    A = np.empty((nv, size))
    for i in range(nv):
        for j in range(size):
            acc = da_dq[i, j] if j < nv else da_dv[i, j - nv]
            for r in range(nv):
                acc += Minv[i, r] * B_x[r, j]
            A[i, j] = acc
    dkx = np.empty((size, size))
    dku = np.empty((size, n))
    for i in range(nv):
        for j in range(size):
            dkx[i, j] = dy_dx[nv + i, j]
            acc = 0.0
            for r in range(size):
                acc += A[i, r] * dy_dx[r, j]
            dkx[nv + i, j] = acc
        for j in range(n):
            dku[i, j] = dy_du[nv + i, j]
            acc = 0.0
            for r in range(size):
                acc += A[i, r] * dy_du[r, j]
            for r in range(nv):
                acc += Minv[i, r] * B_u[r, j]
            dku[nv + i, j] = acc
    w = _RK4_WEIGHTS[s] * h / 6.0
    c = _RK4_NEXT[s] * h
    for i in range(size):
        for j in range(size):
            Fx[i, j] += w * dkx[i, j]
            dy_dx[i, j] = c * dkx[i, j] + (1.0 if i == j else 0.0)
        for j in range(n):
            Fu[i, j] += w * dku[i, j]
            dy_du[i, j] = c * dku[i, j]


def rk4_step(dynamics: Dynamics, x: np.ndarray, tau: np.ndarray, h: float, derivatives: bool = False,
             substeps: int = 1):
    """``substeps`` classical RK4 steps of ``h / substeps`` [s] from ``x`` (2 nv,) with ``tau`` (n,) held.

    One step (``substeps = 1``) is the plant's step.  The accelerations at the stage states are Pinocchio's
    (:class:`Dynamics`); the arithmetic between them is compiled (:func:`_rk4_stage`,
    :func:`_rk4_stage_jacobians`).

    Returns
    -------
    x_next : ndarray, shape (2 nv,)
    Fx, Fu : ndarray, shape (2 nv, 2 nv) and (2 nv, n)
        Only with ``derivatives``: d x_next / d x and d x_next / d tau, by the chain rule through the
        stages (stage s: y_s = x + c_s h k_{s-1}, k_s = [y_s's velocities; a(y_s, tau)]) and the substeps.
    """
    nv, size = dynamics.nv, 2 * dynamics.nv
    model, data = dynamics.pm.model, dynamics.data
    h = h / substeps
    bu = dynamics.B_u @ tau
    x_next = np.array(x, dtype=float)
    if derivatives:
        Fx, Fu = np.eye(size), np.zeros((size, dynamics.n))
    for _ in range(substeps):
        start = x_next.copy()
        y = start.copy()
        f = dynamics.B_x @ y + bu
        if derivatives:
            dy_dx, dy_du = np.eye(size), np.zeros((size, dynamics.n))
            Sx, Su = np.eye(size), np.zeros((size, dynamics.n))
        for s in range(4):
            if derivatives:
                da_dq, da_dv, Minv = pin.computeABADerivatives(model, data, y[:nv], y[nv:], f)
                _rk4_stage_jacobians(s, h, da_dq, da_dv, Minv, dynamics.B_x, dynamics.B_u, dy_dx, dy_du, Sx, Su)
                a = data.ddq
            else:
                a = pin.aba(model, data, y[:nv], y[nv:], f)
            _rk4_stage(s, h, start, y, a, dynamics.B_x, bu, f, x_next)
        if derivatives:  # this substep's map composed with the previous ones'
            Fx, Fu = Sx @ Fx, Sx @ Fu + Su
    return (x_next, Fx, Fu) if derivatives else x_next


#: The RK4 substep h of a node is at most this share of 1 / |lambda|, lambda the fastest eigenvalue of eq. (1)
#: linearised at the start (a lightly damped distal joint is stiff: RK4 is unstable for h lambda < -2.79).
RK4_SPAN = 1.0


def substeps_for(dynamics: Dynamics, x: np.ndarray, tau: np.ndarray, dt: float) -> int:
    """RK4 substeps of a node of ``dt`` [s] that keep h |lambda| <= :data:`RK4_SPAN` (lambda at ``x``, ``tau``)."""
    nv = dynamics.nv
    _, a_x, _ = dynamics.derivatives(x, tau)
    A = np.zeros((2 * nv, 2 * nv))
    A[:nv, nv:] = np.eye(nv)
    A[nv:] = a_x
    rate = float(np.abs(np.linalg.eigvals(A)).max())
    return max(1, int(np.ceil(dt * rate / RK4_SPAN - 1e-9)))


class TipError:
    """The task error e = p_d - p of the tip [m] (pose task: then log3(R_d R^T) [rad]) and its state Jacobian.

    ``p_d`` holds task coordinates as the loop's reference does: the position, then for the pose task
    the rotation vector psi_d of the desired orientation relative to the start, R_d = exp3(psi_d) R0.
    A 2-D task tracks the first two position coordinates.
    """

    def __init__(self, pm: PinocchioModel):
        self.pm = pm
        self.data = pm.model.createData()
        self.m, self.nv = pm.m, pm.model.nv

    def error(self, x: np.ndarray, p_d: np.ndarray, jacobian: bool = False):
        """``e`` (m,) at state ``x`` (2 nv,), and with ``jacobian`` also ``de/dx`` (m, 2 nv)."""
        pm, nv, m = self.pm, self.nv, self.m
        q = x[:nv]
        if jacobian:
            pin.computeJointJacobians(pm.model, self.data, q)
        else:
            pin.forwardKinematics(pm.model, self.data, q)
        placement = pin.updateFramePlacement(pm.model, self.data, pm.tip_id)
        c = min(m, 3)
        e = np.empty(m)
        e[:c] = p_d[:c] - placement.translation[:c]
        if m == 6:
            E = pin.exp3(p_d[3:]) @ pm.R0 @ placement.rotation.T  # R_d R^T
            e[3:] = pin.log3(E)
        if not jacobian:
            return e
        J6 = pin.getFrameJacobian(pm.model, self.data, pm.tip_id, pin.LOCAL_WORLD_ALIGNED)
        de = np.zeros((m, 2 * nv))
        de[:c, :nv] = -J6[:c]
        if m == 6:  # a world rotation rate w of R moves E = R_d R^T by dE = -E [w]x: de = -Jlog3(E) w dt
            de[3:, :nv] = -pin.Jlog3(E) @ J6[3:]
        return e, de


@jit
def _node_cost(span, w_tip, w_tau, w_e, e, vb, H_b, f, Ke_inv, r):
    """``span`` (1/2 w_tip |e|^2 + w_e E + 1/2 w_tau |r|^2) [J s], E the vibration energy
    (:func:`flexbase.optimal.energy.energy`), r = tau - g_m the torque about gravity (size 0 at the last node)."""
    c = w_e * energy(vb, H_b, f, Ke_inv)
    for i in range(e.shape[0]):
        c += 0.5 * w_tip * e[i] * e[i]
    for i in range(r.shape[0]):
        c += 0.5 * w_tau * r[i] * r[i]
    return span * c


@jit
def _node_cost_derivatives(span, w_tip, w_tau, w_e, e, de, vb, H_b, grad_kinetic, f, Jf, Ke_inv, r, G,
                           Lx, Lxx, Lu, Luu, Lxu):
    """The gradient and Gauss-Newton Hessian of :func:`_node_cost` into ``Lx`` (2 nv,), ``Lxx`` (2 nv, 2 nv),
    ``Lu`` (n,), ``Luu`` (n, n), ``Lxu`` (2 nv, n) (the last three of size 0 at the last node).

    ``de`` (m, 2 nv): e's Jacobian; ``grad_kinetic``, ``Jf``: the energy's
    (:func:`flexbase.optimal.energy.add_energy_derivatives`); ``G`` (n, nv): dg_m/d(xi, q), so that
    d r / d(xi, q) = -G and d r / d tau = I.
    """
    size = Lx.shape[0]
    nv = size // 2
    n = r.shape[0]
    for i in range(size):
        acc = 0.0
        for a in range(e.shape[0]):
            acc += w_tip * de[a, i] * e[a]
        Lx[i] = acc
        for j in range(size):
            acc = 0.0
            for a in range(e.shape[0]):
                acc += w_tip * de[a, i] * de[a, j]
            Lxx[i, j] = acc
    add_energy_derivatives(w_e, vb, H_b, grad_kinetic, f, Jf, Ke_inv, Lx, Lxx)
    for i in range(nv):  # the torque cost's configuration terms: -G^T r, G^T G, -G^T
        acc = 0.0
        for a in range(n):
            acc -= w_tau * G[a, i] * r[a]
        Lx[i] += acc
        for j in range(nv):
            acc = 0.0
            for a in range(n):
                acc += w_tau * G[a, i] * G[a, j]
            Lxx[i, j] += acc
        for a in range(n):
            Lxu[i, a] = -span * w_tau * G[a, i]
    for i in range(size):
        Lx[i] *= span
        for j in range(size):
            Lxx[i, j] *= span
    for a in range(n):
        Lu[a] = span * w_tau * r[a]
        for b in range(n):
            Luu[a, b] = span * w_tau if a == b else 0.0


class _NodeData(crocoddyl.ActionDataAbstract):
    pass


class OcpNode(crocoddyl.ActionModelAbstract):
    """One node of the problem: an RK4 step of eq. (1) over ``dt`` and the cost at the node (module docstring).

    Parameters
    ----------
    dynamics : Dynamics
    tip : TipError
    energy : VibrationEnergy
    weights : Weights
    dt : float or None
        The node's interval [s]; None for the last node (cost only, times ``weights.terminal``).
    p_d : ndarray, shape (m,)
        The tip reference at the node [m (, rad)] (settable: ``node.p_d = ...``).
    tau_max : ndarray, shape (n,), optional
        Joint torque limits [N m] (bounds of box-FDDP).
    substeps : int
        RK4 steps per node (:func:`substeps_for`).

    The models a problem's nodes share (dynamics, tip, energy) hold Pinocchio data as scratch: one problem
    is solved by one thread.
    """

    def __init__(self, dynamics: Dynamics, tip: TipError, energy: VibrationEnergy, weights: Weights, dt: float | None,
                 p_d: np.ndarray, tau_max: np.ndarray | None = None, substeps: int = 1):
        crocoddyl.ActionModelAbstract.__init__(self, crocoddyl.StateVector(2 * dynamics.nv), dynamics.n, 1)
        self.dynamics, self.tip, self.energy, self.weights, self.dt = dynamics, tip, energy, weights, dt
        self.substeps = int(substeps)
        self.p_d = np.asarray(p_d, dtype=float)
        self.terminal = dt is None
        self.span = weights.terminal if dt is None else float(dt)
        self.energy_weight = 1.0
        if tau_max is not None and not self.terminal:
            self.u_lb, self.u_ub = -np.asarray(tau_max, dtype=float), np.asarray(tau_max, dtype=float)

    def createData(self):
        return _NodeData(self)

    def calc(self, data, x, u=None):
        w, k, nv = self.weights, self.dynamics.k, self.dynamics.nv
        terminal = u is None or self.terminal
        data.xnext = x if terminal else rk4_step(self.dynamics, x, u, self.dt, substeps=self.substeps)
        g = self.energy.gravity(x)
        r = np.zeros(0) if terminal else u - g[k:]
        data.cost = _node_cost(self.span, w.tip, w.torque, self.energy_weight, self.tip.error(x, self.p_d),
                               x[nv : nv + k].copy(), self.energy.inertia(x), self.energy.imbalance(x, g),
                               self.energy.Ke_inv, r)

    def calcDiff(self, data, x, u=None):
        w, k, nv = self.weights, self.dynamics.k, self.dynamics.nv
        terminal = u is None or self.terminal
        e, de = self.tip.error(x, self.p_d, jacobian=True)
        H_b, grad_kinetic = self.energy.inertia_gradient(x, True)
        g, dg = self.energy.gravity(x, True)
        if terminal:
            r, Lu, Luu, Lxu = np.zeros(0), np.zeros(0), np.zeros((0, 0)), np.zeros((2 * nv, 0))
        else:
            _, data.Fx, data.Fu = rk4_step(self.dynamics, x, u, self.dt, derivatives=True, substeps=self.substeps)
            r, Lu, Luu, Lxu = u - g[k:], data.Lu, data.Luu, data.Lxu
        # Crocoddyl's data arrays are writable views of its own storage: written in place
        _node_cost_derivatives(self.span, w.tip, w.torque, self.energy_weight, e, de, x[nv : nv + k].copy(), H_b,
                               grad_kinetic, self.energy.imbalance(x, g), self.energy.jacobian(dg),
                               self.energy.Ke_inv, r, np.ascontiguousarray(dg[k:]), data.Lx, data.Lxx, Lu, Luu, Lxu)


def build_problem(pm: PinocchioModel, x0: np.ndarray, p_des: np.ndarray, dt: float, weights: Weights,
                  xi_eq: np.ndarray, tau_max: np.ndarray | None = None) -> crocoddyl.ShootingProblem:
    """The shooting problem of the module docstring from ``x0`` over the references ``p_des``.

    Parameters
    ----------
    pm : PinocchioModel
        The controller's model (:func:`flexbase.dynamics.pinocchio.build_pinocchio`); for the pose
        task ``pm.R0`` is the start orientation the references' rotation vectors are relative to.
    x0 : ndarray, shape (2 nv,)
        Initial state [xi, q, vb, dq].
    p_des : ndarray, shape (N + 1, m)
        Desired task coordinates at the nodes t_i = i dt [m (, rad)].
    dt : float
        Node spacing [s].
    weights : Weights
    xi_eq : ndarray, shape (k,)
        Base equilibrium the vibration is measured from [m or rad].
    tau_max : ndarray, shape (n,), optional
        Joint torque limits [N m].

    Returns
    -------
    crocoddyl.ShootingProblem
        N running nodes and the last one (:class:`OcpNode`), each of :func:`substeps_for` RK4 steps.
    """
    k = pm.k
    dynamics, tip = Dynamics(pm), TipError(pm)
    energy = VibrationEnergy(pm, xi_eq, np.asarray(x0, dtype=float)[k : k + pm.n])
    substeps = substeps_for(dynamics, np.asarray(x0, dtype=float), np.zeros(pm.n), dt)
    last = len(p_des) - 1
    nodes = [OcpNode(dynamics, tip, energy, weights, dt if i < last else None, p, tau_max, substeps)
             for i, p in enumerate(p_des)]
    problem = crocoddyl.ShootingProblem(np.asarray(x0, dtype=float), nodes[:-1], nodes[-1])
    set_references(problem, p_des)
    return problem


def set_references(problem: crocoddyl.ShootingProblem, p_des: np.ndarray) -> None:
    """Track ``p_des`` (N + 1, m) at the nodes of ``problem``; the energy weight of the nodes from the path's end on
    (:func:`path_end`) becomes their ``Weights.settle``, the others' 1."""
    end = path_end(p_des)
    for i, (node, p) in enumerate(zip([*problem.runningModels, problem.terminalModel], p_des)):
        node.p_d = np.asarray(p, dtype=float)
        node.energy_weight = node.weights.settle if i > end else 1.0


def path_end(p_des: np.ndarray) -> int:
    """The index of the first of the references ``p_des`` (N + 1, m) from which they stay at their last value."""
    moving = np.flatnonzero(np.any(p_des != p_des[-1], axis=1))
    return int(moving[-1] + 1) if moving.size else 0
