"""Solving the optimal-control problem of a scenario: the reference at the nodes, a start, the solution.

:func:`solve_scenario` samples the scenario's tip reference with flexbase's own reference
functions (:func:`reference_samples`: every path type the loop tracks), builds the problem of
:mod:`flexbase.optimal.problem` over the whole run (path and settle) on a grid of ``dt``, starts it
from a kinematic solution (:func:`initial_guess`: the tip on the path by differential inverse
kinematics, the base at rest) and solves it by Crocoddyl's FDDP, or box-FDDP within torque limits.
The result, :class:`OcpSolution`, holds the optimal states, torques and the Riccati feedback gains,
and gives the closed-loop torque ``tau*(t) + K*(t) (x*(t) - x)`` (:meth:`OcpSolution.torque`) that
:class:`flexbase.optimal.policy.Policy` holds over each node's interval.
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass, replace

import crocoddyl
import numpy as np
import pinocchio as pin

from ..dynamics.pinocchio import PinocchioModel
from ..errors import FlexbaseError
from .problem import TipError, Weights, build_problem

#: The loop's reference state at the start: virtual time [s] and its rate (flexbase.controllers.trajectory).
REFERENCE_START = (0.0, 1.0)
#: Crocoddyl's stopping threshold on the squared gradient of the Hamiltonian (its th_stop): in effect none (it must be
#: positive).  It is absolute,
#: and the costs here span 1e-5 (paper-slow) to 1 J s (a gravity robot): the stages stop on the relative cost decrease
#: (:data:`TOLERANCE`) or their iteration budget instead.
STOP_THRESHOLD = float(np.finfo(float).tiny)
#: Coarse to fine (:func:`solve_reference`): the coarse grid's factor, the fewest nodes worth a coarse stage, the
#: iterations per chunk and the relative cost decrease per chunk below which a stage stops.
COARSE, MIN_COARSE_NODES, CHUNK, TOLERANCE = 5, 20, 25, 1e-3
#: The solver's first regularization from the kinematic start (large: its first full step is taken) and from a
#: warm start (Crocoddyl's default for a good guess).
COLD_REGULARIZATION, WARM_REGULARIZATION = 0.1, 1e-3


@dataclass(frozen=True)
class OcpSolution:
    """A solved problem: the optimal motion on the grid t_i = t0 + i dt, with its feedback gains.

    Attributes
    ----------
    t : ndarray, shape (N + 1,)
        Node times [s].
    x : ndarray, shape (N + 1, 2 nv)
        Optimal states [xi, q, vb, dq].
    tau : ndarray, shape (N, n)
        Optimal torques, each held over its node's interval [N m].
    K : ndarray, shape (N, n, 2 nv)
        Feedback gains of the Riccati pass: ``tau = tau_i + K_i (x_i - x)``.
    cost : float
        The problem's cost at the solution [J s].
    iterations : int
    solve_time_s : float
        Wall time of the solver [s].
    solver : str
        ``fddp`` or ``box-fddp``.
    converged : bool
        Whether the solver met its stopping threshold within its iterations.
    """

    t: np.ndarray
    x: np.ndarray
    tau: np.ndarray
    K: np.ndarray
    cost: float
    iterations: int
    solve_time_s: float
    solver: str
    converged: bool

    @property
    def dt(self) -> float:
        """Node spacing [s]."""
        return float(self.t[1] - self.t[0])

    def node(self, t: float) -> int:
        """The running node whose interval holds time ``t`` [s] (the first before, the last after the grid)."""
        i = int(np.floor((t - self.t[0]) / self.dt + 1e-9))
        return min(max(i, 0), len(self.tau) - 1)

    def torque(self, i: int, x: np.ndarray) -> np.ndarray:
        """The feedback torque (n,) [N m] of node ``i`` at the state ``x`` (2 nv,) measured at its time:
        ``tau_i + K_i (x_i - x)``, the policy of the Riccati pass (held over the node's interval)."""
        return self.tau[i] + self.K[i] @ (self.x[i] - x)

    def report(self) -> dict:
        """The ``ocp`` object of summary.json (SPEC section 9), plus the grid: ``nodes``, ``dt_s``, ``converged``."""
        return {"solver": self.solver, "iterations": int(self.iterations), "cost": float(self.cost),
                "solve_time_s": float(self.solve_time_s), "converged": bool(self.converged),
                "nodes": int(len(self.t)), "dt_s": self.dt}


def reference_samples(ref_fn, ref_p, terms, k: int, dt: float, samples: int) -> np.ndarray:
    """The tip reference at the control samples t_i = i dt, i < ``samples``, as the loop evaluates it.

    Parameters
    ----------
    ref_fn, ref_p
        A reference of :mod:`flexbase.controllers.trajectory` and its parameters
        (``ref_fn(t, z, terms, k, params) -> (p, v, a, z_next)``); its state z starts at
        :data:`REFERENCE_START` and is carried from sample to sample.
    terms : Terms
        Model terms handed to every call: those at the start (a reference that reads the state, such as
        the coupling-warped timing, is evaluated along the start's terms).
    k : int
        Base directions.
    dt : float
        Control step [s].
    samples : int

    Returns
    -------
    ndarray, shape (samples, m)
        Desired task coordinates [m (, rad)].
    """
    z = np.array(REFERENCE_START)
    out = []
    for i in range(samples):
        p, _, _, z = ref_fn(i * dt, z, terms, k, ref_p)
        out.append(np.array(p, dtype=float))
    return np.array(out)


def initial_guess(pm: PinocchioModel, x0: np.ndarray, p_des: np.ndarray, dt: float) -> tuple[list, list]:
    """A start for the solver: the tip on the references by differential inverse kinematics, the base at rest.

    The arm's joints follow q_{i+1} = q_i + J^+ e_i (one Gauss-Newton step per node on the task error
    e of :class:`flexbase.optimal.problem.TipError`, J its arm columns) with the base held at x0's
    deflection; velocities and accelerations by differences; torques by inverse dynamics of eq. (1)'s
    arm rows with the base at rest (RNEA plus D_m dq).  Not dynamically consistent (the base would
    move): FDDP closes the gaps.

    Returns
    -------
    xs : list of ndarray (2 nv,), N + 1 of them
    us : list of ndarray (n,), N of them
    """
    k, n = pm.k, pm.n
    nv = k + n
    tip = TipError(pm)
    x = np.array(x0, dtype=float)
    x[nv:] = 0.0
    qs = [x[:nv].copy()]
    for p in p_des[1:]:
        e, de = tip.error(x, p, jacobian=True)
        x[k:nv] -= np.linalg.pinv(de[:, k:nv]) @ e
        qs.append(x[:nv].copy())
    qs = np.array(qs)
    dq = np.gradient(qs, dt, axis=0)
    ddq = np.gradient(dq, dt, axis=0)
    dq[:, :k] = 0.0
    ddq[:, :k] = 0.0
    data = pm.model.createData()
    xs = [np.concatenate([qs[0], np.asarray(x0)[nv:]])] + [np.concatenate([q, v]) for q, v in zip(qs[1:], dq[1:])]
    us = [pin.rnea(pm.model, data, q, v, a)[k:] + pm.D_m * v[k:] for q, v, a in zip(qs[:-1], dq[:-1], ddq[:-1])]
    return xs, us


def solve(problem: crocoddyl.ShootingProblem, xs: list, us: list, t0: float, dt: float, max_iterations: int,
          bounded: bool, regularization: float = COLD_REGULARIZATION) -> OcpSolution:
    """Solve ``problem`` from the start ``xs``, ``us`` by FDDP (``bounded``: box-FDDP); the nodes at t0 + i dt.

    ``regularization``: the solver's first one (:data:`COLD_REGULARIZATION`, :data:`WARM_REGULARIZATION`).
    """
    solver = crocoddyl.SolverBoxFDDP(problem) if bounded else crocoddyl.SolverFDDP(problem)
    solver.th_stop = STOP_THRESHOLD
    start = time.perf_counter()
    converged = solver.solve(xs, us, int(max_iterations), False, float(regularization))
    elapsed = time.perf_counter() - start
    x = np.array(solver.xs)
    if not np.all(np.isfinite(x)):
        raise FlexbaseError("optimal: the solver's trajectory is not finite; allowed: a coarser gains.ocp_dt or "
                            "smaller gains.tip_weight")
    return OcpSolution(
        t=t0 + dt * np.arange(problem.T + 1),
        x=x,
        tau=np.array(solver.us),
        K=np.array(solver.K),
        cost=float(solver.cost),
        iterations=int(solver.iter),
        solve_time_s=elapsed,
        solver="box-fddp" if bounded else "fddp",
        converged=bool(converged),
    )


def solve_reference(pm: PinocchioModel, x0: np.ndarray, p_des: np.ndarray, dt: float, weights: Weights,
                    xi_eq: np.ndarray, tau_max: np.ndarray | None, max_iterations: int,
                    start: tuple[np.ndarray, np.ndarray] | None = None) -> OcpSolution:
    """The optimal motion from ``x0`` over the references ``p_des`` (N + 1, m) at the nodes i ``dt``.

    Coarse to fine: the problem (:func:`flexbase.optimal.problem.build_problem`) is solved first on a grid
    :data:`COARSE` times coarser (every :data:`COARSE`-th reference; when that leaves at least
    :data:`MIN_COARSE_NODES` nodes), from ``start`` (states (N + 1, 2 nv) and torques (N + 1, n) of a run at
    the nodes, e.g. :attr:`Setup.start`) or else :func:`initial_guess`, for up to ``max_iterations`` iterations,
    then on the grid of ``dt`` from that solution (states interpolated, torques held) for up to
    ``max_iterations / COARSE``; each stage stops early when :data:`CHUNK` iterations lower the cost by
    less than :data:`TOLERANCE` of it (FDDP converges linearly here: the self-motion is cheap in the
    Gauss-Newton model).  The solution reports the iterations of both stages and the wall time of both;
    ``converged``: the last stage stopped early.  ``tau_max`` (n,) [N m] or None.
    """
    began = time.perf_counter()
    stages = [(1, max_iterations)]
    if len(p_des) > COARSE * MIN_COARSE_NODES:
        stages = [(COARSE, max_iterations), (1, max(1, max_iterations // COARSE))]
    solution, iterations = None, 0
    for factor, budget in stages:
        refs = p_des[::factor]
        problem = build_problem(pm, x0, refs, factor * dt, weights, xi_eq, tau_max)
        if solution is not None:
            xs, us = refined(solution, factor * dt, len(refs))
        elif start is not None:
            xs, us = list(start[0][::factor]), list(start[1][::factor][: len(refs) - 1])
            xs[0] = np.asarray(x0, dtype=float)
        else:
            xs, us = initial_guess(pm, x0, refs, factor * dt)
        solution = solve_until(problem, xs, us, factor * dt, budget, tau_max is not None)
        iterations += solution.iterations
    return replace(solution, iterations=iterations, solve_time_s=time.perf_counter() - began)


def refined(solution: OcpSolution, dt: float, nodes: int) -> tuple[list, list]:
    """``solution`` on the grid i ``dt``, i < ``nodes``: states interpolated linearly, torques held."""
    t = dt * np.arange(nodes)
    xs = [np.array([np.interp(ti, solution.t, col) for col in solution.x.T]) for ti in t]
    us = [solution.tau[solution.node(ti)].copy() for ti in t[:-1]]
    return xs, us


def solve_until(problem: crocoddyl.ShootingProblem, xs: list, us: list, dt: float, max_iterations: int,
                bounded: bool) -> OcpSolution:
    """:func:`solve` in chunks of :data:`CHUNK` iterations until one lowers the cost by less than :data:`TOLERANCE`
    of it or ``max_iterations`` are done; ``converged``: it stopped early."""
    iterations, elapsed, regularization = 0, 0.0, COLD_REGULARIZATION
    cost = problem.calc(xs, us)
    while True:
        solution = solve(problem, xs, us, 0.0, dt, min(CHUNK, max_iterations - iterations), bounded, regularization)
        iterations += solution.iterations
        elapsed += solution.solve_time_s
        done = solution.converged or cost - solution.cost < TOLERANCE * abs(solution.cost)
        if done or iterations >= max_iterations or solution.iterations == 0:
            return replace(solution, iterations=iterations, solve_time_s=elapsed, converged=done)
        xs, us, cost, regularization = list(solution.x), list(solution.tau), solution.cost, WARM_REGULARIZATION


@dataclass(frozen=True)
class Setup:
    """What the problem of a run is made of (:meth:`from_run`).

    Attributes
    ----------
    pm : PinocchioModel
        The controller's model (for the pose task with its start orientation as ``pm.R0``).
    x0 : ndarray, shape (2 nv,)
        Initial state.
    reference : ndarray, shape (S, m)
        The tip reference at every control sample of the run (:func:`reference_samples`).
    control_dt : float
        Control step [s].
    xi_eq : ndarray, shape (k,)
        The base equilibrium at the start.
    tau_max : ndarray, shape (n,) or None
        Joint torque limits [N m] (inf: none on that joint); None: no joint has one.
    start : tuple of ndarray or None
        A run of the floor method on the controller's model (:func:`floor_run`): its states (S, 2 nv) and
        torques (S, n) at the control samples, the solver's start; None: the kinematic start.
    """

    pm: PinocchioModel
    x0: np.ndarray
    reference: np.ndarray
    control_dt: float
    xi_eq: np.ndarray
    tau_max: np.ndarray | None
    start: tuple | None = None

    @classmethod
    def from_run(cls, run, start: bool = False) -> Setup:
        """The setup of a run (:class:`flexbase.loop.setup.RunContext`): its controller's model, start, limits and
        the reference the loop tracks, sampled at every control sample by :func:`reference_samples` along the
        start's terms; with ``start`` the floor method's run (:func:`floor_run`) as the solver's start."""
        from ..dynamics.pinocchio import build_pinocchio

        scenario, robot, model = run.scenario, run.robot, run.model
        pm = model.pinocchio or build_pinocchio(robot)  # the pose task's start orientation is set on model.pinocchio
        terms = model.terms(run.x0, model.params)
        samples = scenario.steps + 1
        reference = reference_samples(run.ref_fn, run.ref_p, terms, robot.k, scenario.dt, samples)
        tau_max = np.asarray(run.limits.tau_max, dtype=float)
        return cls(pm, np.array(run.x0, dtype=float), reference, scenario.dt, np.asarray(scenario.xi_eq, dtype=float),
                   tau_max.copy() if np.any(np.isfinite(tau_max)) else None,
                   floor_run(scenario, robot, samples) if start else None)

    def stride(self, dt: float) -> int:
        """Control steps per node of a grid of about ``dt`` [s]: the nearest whole number of them, at least one."""
        return max(1, int(round(dt / self.control_dt)))


#: The method whose run starts the solver (the benchmark's floor: it completes on every shipped scenario).
FLOOR = "pinv"


def floor_run(scenario, robot, samples: int) -> tuple[np.ndarray, np.ndarray] | None:
    """The states (S, 2 nv) and torques (S, n) of :data:`FLOOR` running ``scenario`` on the model ``robot``
    (the pinocchio plant of that robot, every control sample logged), or None if it did not complete.

    A start for the solver that tracks the tip and is (on the grid of the control step exactly) feasible:
    FDDP only lowers the cost from it.
    """
    from ..loop.simulate import simulate

    floor = scenario.replace(controller=FLOOR, controller_gains={}, plant="pinocchio", robot=robot, log_rate=None)
    result = simulate(floor)
    if not result.completed or len(result.t) != samples:
        return None
    x = np.hstack([result.xi, result.q, result.vb, result.dq])
    return x, np.asarray(result.tau, dtype=float)


def solve_scenario(setup: Setup, dt: float, weights: Weights, max_iterations: int) -> OcpSolution:
    """The ``optimal`` controller's solve: the problem over the whole run on a grid of ``dt`` [s].

    The run's length is covered by whole nodes: N = (samples - 1) / stride, the last node at the last
    sample's time or before it.
    """
    stride = setup.stride(dt)
    p_des = setup.reference[::stride]
    start = None if setup.start is None else (setup.start[0][::stride], setup.start[1][::stride])
    return solve_reference(setup.pm, setup.x0, p_des, stride * setup.control_dt, weights, setup.xi_eq, setup.tau_max,
                           max_iterations, start)


def run_cost(setup: Setup, dt: float, weights: Weights, x: np.ndarray, tau: np.ndarray) -> float:
    """The cost that ``optimal`` minimises on the grid of ``dt`` [s], of a run: its states and torques at the nodes.

    Parameters
    ----------
    setup : Setup
    dt : float
        Node spacing [s], a whole multiple of the control step.
    weights : Weights
    x : ndarray, shape (S, 2 nv)
        The run's state at every control sample (S = the run's samples).
    tau : ndarray, shape (S, n)
        The torque held after every sample [N m].

    Returns
    -------
    float
        The problem's cost [J s] at the run's states and torques (each node's cost at its own state: the
        run need not follow the problem's dynamics exactly).
    """
    stride = setup.stride(dt)
    problem = build_problem(setup.pm, setup.x0, setup.reference[::stride], stride * setup.control_dt, weights,
                            setup.xi_eq, setup.tau_max)
    return float(problem.calc(list(np.asarray(x)[::stride][: problem.T + 1]),
                              list(np.asarray(tau)[::stride][: problem.T])))


def problem_key(setup: Setup, dt: float, weights: Weights, max_iterations: int) -> str:
    """A hash (hex) of everything :func:`solve_scenario` reads: the model, the start, the reference, the limits, the
    solver's start, the grid, the weights, the budget, and the code (this package's source, Crocoddyl's and
    Pinocchio's versions).  Equal keys, equal solutions."""
    from pathlib import Path

    pm = setup.pm
    h = hashlib.sha256()
    h.update(pm.model.saveToString().encode())
    for source in sorted(Path(__file__).parent.glob("*.py")):
        h.update(source.read_bytes())
    h.update(f"{crocoddyl.__version__} {pin.__version__} {pm.tip_id} {setup.control_dt!r} {dt!r} {max_iterations}"
             f" {tuple(map(float, weights))!r} {setup.tau_max is None} {setup.start is None}".encode())
    arrays = [pm.model.gravity.linear, pm.K_b, pm.D_b, pm.D_m, pm.R0, setup.x0, setup.reference, setup.xi_eq]
    arrays += [] if setup.tau_max is None else [setup.tau_max]
    arrays += [] if setup.start is None else list(setup.start)
    for a in arrays:
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    return h.hexdigest()


def stored_solve(setup: Setup, dt: float, weights: Weights, max_iterations: int, store=None) -> tuple[OcpSolution,
                                                                                                        bool]:
    """:func:`solve_scenario`, kept in the folder ``store`` (None: not kept) under :func:`problem_key`.

    A problem solved before (the same key) is read back instead of solved again.  Returns the solution and whether
    it was read back.
    """
    from pathlib import Path

    from ..results.store import atomic

    path = None if store is None else Path(store) / f"ocp-{problem_key(setup, dt, weights, max_iterations)}.npz"
    if path is not None and path.exists():
        try:
            with np.load(path) as f:
                return OcpSolution(t=f["t"], x=f["x"], tau=f["tau"], K=f["K"], cost=float(f["cost"]),
                                   iterations=int(f["iterations"]), solve_time_s=float(f["solve_time_s"]),
                                   solver=str(f["solver"]), converged=bool(f["converged"])), True
        except (OSError, ValueError, KeyError):  # a damaged file: solved again and replaced
            pass
    solution = solve_scenario(setup, dt, weights, max_iterations)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic(path) as tmp, open(tmp, "wb") as f:
            np.savez(f, t=solution.t, x=solution.x, tau=solution.tau, K=solution.K, cost=solution.cost,
                     iterations=solution.iterations, solve_time_s=solution.solve_time_s, solver=solution.solver,
                     converged=solution.converged)
    return solution, False
