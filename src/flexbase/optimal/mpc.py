"""Model-predictive control: the problem of :mod:`flexbase.optimal.problem` over a receding horizon.

Every ``1 / rate`` seconds, at the control sample t_j, the problem is solved again from the measured
state over the nodes t_j + i dt, i <= N = horizon / dt, with the tip reference at those times (held at
its last sample past the run's end), warm-started from the previous solution shifted to the new
nodes (:func:`shifted`); between solves the latest solution's torques and feedback gains act
(:class:`flexbase.optimal.policy.Policy`).  The first solve starts from the kinematic guess
of :func:`flexbase.optimal.solve.initial_guess` and may take more iterations than the later ones.
"""

from __future__ import annotations

import numpy as np

from ..errors import FlexbaseError
from .policy import Policy
from .problem import Weights, build_problem, rk4_step, set_references
from .solve import COLD_REGULARIZATION, WARM_REGULARIZATION, OcpSolution, Setup, initial_guess, solve


def shifted(solution: OcpSolution, t: np.ndarray, x0: np.ndarray, dynamics) -> tuple[list, list]:
    """A warm start at the node times ``t`` (N + 1,) [s], spaced as ``solution``'s: its states (linearly
    interpolated) and torques (each node's interval's), the first state ``x0``; past its end the last
    torque is held and the states are stepped on by ``dynamics`` (:func:`flexbase.optimal.problem.rk4_step`)."""
    dt = solution.dt
    xs, us = [np.array(x0, dtype=float)], []
    for ti in t[1:]:
        us.append(solution.tau[solution.node(ti - dt)].copy())
        if ti <= solution.t[-1] + 1e-9 * dt:
            xs.append(np.array([np.interp(ti, solution.t, col) for col in solution.x.T]))
        else:
            xs.append(rk4_step(dynamics, xs[-1], us[-1], dt))
    return xs, us


class RecedingHorizon:
    """The ``mpc`` controller's state: its problem, its latest solution and its solve statistics.

    Parameters
    ----------
    setup : Setup
        The scenario's model, start, reference and limits (:meth:`flexbase.optimal.solve.Setup.from_scenario`).
    horizon : float
        Length of the problem [s].
    rate : float
        Solves per second [Hz].
    dt : float
        Node spacing [s], a whole multiple of ``control_dt``.
    weights : Weights
    iterations : int
        Solver iterations per solve.
    first_iterations : int
        Solver iterations of the first solve.

    Attributes
    ----------
    solve_times : list of float
        Wall time of every solve [s].
    failed : int
        Solves whose iterates went non-finite (the previous solution went on acting).
    """

    def __init__(self, setup: Setup, horizon: float, rate: float, dt: float, weights: Weights, iterations: int,
                 first_iterations: int):
        self.pm, self.reference, self.control_dt = setup.pm, setup.reference, setup.control_dt
        self.stride = setup.stride(dt)
        self.period, self.dt = 1.0 / float(rate), self.stride * setup.control_dt
        self.nodes = max(1, int(round(horizon / self.dt)))
        self.tau_max, self.iterations, self.first_iterations = setup.tau_max, int(iterations), int(first_iterations)
        self.problem = build_problem(self.pm, setup.x0, self._references(0.0), self.dt, weights, setup.xi_eq,
                                     setup.tau_max)
        self.reset()

    def reset(self) -> None:
        """Start again: no solution yet, no solves counted."""
        self.solution: OcpSolution | None = None
        self.policy: Policy | None = None
        self.next_solve = 0.0
        self.solve_times: list[float] = []
        self.failed = 0

    def _references(self, t: float) -> np.ndarray:
        """The tip reference at the nodes t + i dt (N + 1, m), the last sample past the end."""
        first = int(round(t / self.control_dt))
        idx = np.minimum(first + self.stride * np.arange(self.nodes + 1), len(self.reference) - 1)
        return self.reference[idx]

    def torque(self, t: float, x: np.ndarray) -> np.ndarray:
        """The torque (n,) [N m] at time ``t`` [s] and measured state ``x`` (2 nv,); solves again when due."""
        if self.solution is None or t >= self.next_solve - 1e-9 * self.period:
            self._solve(t, x)
            self.next_solve = t + self.period
        return self.policy.torque(t, x)

    def _solve(self, t: float, x: np.ndarray) -> None:
        set_references(self.problem, self._references(t))
        self.problem.x0 = np.asarray(x, dtype=float)
        times = t + self.dt * np.arange(self.nodes + 1)
        if self.solution is None:
            xs, us = initial_guess(self.pm, x, self._references(t), self.dt)
            iterations, regularization = self.first_iterations, COLD_REGULARIZATION
        else:
            xs, us = shifted(self.solution, times, x, self.problem.terminalModel.dynamics)
            iterations, regularization = self.iterations, WARM_REGULARIZATION
        try:
            solution = solve(self.problem, xs, us, t, self.dt, iterations, self.tau_max is not None, regularization)
        except FlexbaseError:  # a non-finite iterate: the previous solution goes on (or the first guess's torques)
            self.failed += 1
            if self.solution is None:
                raise
            return
        self.solution = solution
        self.policy = Policy(solution)
        self.solve_times.append(solution.solve_time_s)

    def report(self) -> dict:
        """The ``ocp`` object of summary.json for ``mpc`` (SPEC section 9), plus its horizon and rate."""
        times = np.array(self.solve_times)
        return {"solves": int(len(times)), "solve_time_median_s": float(np.median(times)) if len(times) else None,
                "solve_time_max_s": float(times.max()) if len(times) else None, "failed_solves": self.failed,
                "horizon_s": self.nodes * self.dt, "rate_hz": 1.0 / self.period, "dt_s": self.dt}

