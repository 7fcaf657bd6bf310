"""``optimal``: the optimum of SPEC section 9, solved before the run and applied with its feedback gains.

Before the loop (``prepare``) one optimal-control problem over the whole run, path and settle, is solved on the
controller's model of eq. (1) (:mod:`flexbase.optimal`: RK4 nodes of the plant's dynamics on a grid of
``ocp_dt``; cost dt [1/2 w_tip |e|^2 + w_E E + 1/2 w_tau |tau - g_m|^2], e the tip's error against the reference
the loop tracks, E the base's vibration energy, w_E = 1 along the path and ``settle_weight`` after it; the
joint torque limits as bounds, box-FDDP), starting from the floor method's run (``pinv``).  The run then applies
the solution and its Riccati gains,

    tau = tau*_i + K*_i (x*_i - x),

x the state measured at the node's time t_i, held until the next node (:func:`flexbase.optimal.policy.held_torque`).
summary.json's ``ocp`` reports the solve (:data:`flexbase.loop.metrics.OCP_FIELDS`).  A run given a ``store``
(``flexbase.simulate(..., store=DIR)``, :attr:`flexbase.loop.setup.RunContext.store`) reads a problem solved
before back from it: runs of one problem (other plants, noise or logging) solve it once.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._jit import jit
from ..controllers.base import ControlLaw, Gain
from ..structs import TorqueOutput
from .policy import held_torque

#: The gains of the problem that ``optimal`` and ``mpc`` share (``mpc`` with other defaults).
OCP_GAINS = (
    Gain("ocp_dt", "s", "node spacing of the problem's grid (the nearest whole number of control steps)",
         default=0.01),
    Gain("tip_weight", "N/m", "w_tip: a tip error e costs what a spring of this stiffness stretched by e stores",
         default=1e6),
    Gain("torque_weight", "J/(N m)^2", "w_tau: the weight of the squared torque about gravity, tau - g_m(q)",
         default=1e-4),
    Gain("settle_weight", "-", "w_E after the path: how many times the base's vibration energy counts once the "
                               "reference rests (1: SPEC section 9's plain sum)", default=100.0),
)
GAINS = OCP_GAINS + (Gain("max_iterations", "-", "the solver's iteration budget on the coarse grid (a fifth of it "
                                                 "on the fine one)", default=300.0),)


class OptimalParams(NamedTuple):
    """What ``optimal``'s ``torque`` receives: the solution on the nodes t_i = i dt and the held torque.

    Attributes
    ----------
    dt : float
        Node spacing [s].
    x : ndarray, shape (N + 1, 2 nv)
        Optimal states.
    tau : ndarray, shape (N, n)
        Optimal torques [N m].
    K : ndarray, shape (N, n, 2 nv)
        Feedback gains.
    held : ndarray, shape (n + 1,)
        The node whose torque is held (-1: none yet), then that torque (:func:`held_torque`); reset by ``reset``.
    iterations : int
    cost : float
        [J s]
    solve_time_s : float
    converged, bounded, stored : bool
        The solve stopped on its tolerance; box-FDDP within torque limits; read back from the store.
    """

    dt: float
    x: np.ndarray
    tau: np.ndarray
    K: np.ndarray
    held: np.ndarray
    iterations: int
    cost: float
    solve_time_s: float
    converged: bool
    bounded: bool
    stored: bool


def weights(gains: dict, dt: float):
    """The problem's :class:`~flexbase.optimal.problem.Weights` from a run's gains (by name), on nodes of ``dt`` [s]
    (the last node's cost stands for one node's interval)."""
    from .problem import Weights

    return Weights(gains["tip_weight"], gains["torque_weight"], dt, gains["settle_weight"])


def prepare(run) -> OptimalParams:
    """Solve the run's problem (module docstring; read back from ``run.store`` when solved before)."""
    from .solve import Setup, stored_solve

    setup = Setup.from_run(run, start=True)
    dt = setup.stride(run.gains["ocp_dt"]) * setup.control_dt
    solution, stored = stored_solve(setup, dt, weights(run.gains, dt), int(round(run.gains["max_iterations"])),
                                    run.store)
    return OptimalParams(solution.dt, solution.x, solution.tau, solution.K, np.full(solution.tau.shape[1] + 1, -1.0),
                         solution.iterations, solution.cost, solution.solve_time_s, solution.converged,
                         solution.solver == "box-fddp", stored)


@jit
def torque(inp, p):
    return TorqueOutput(held_torque(inp.t, inp.x, 0.0, p.dt, p.x, p.tau, p.K, p.held), True)


def report(p: OptimalParams) -> dict:
    """summary.json's ``ocp`` (:data:`flexbase.loop.metrics.OCP_FIELDS`)."""
    return {"ocp": {"solver": "box-fddp" if p.bounded else "fddp", "iterations": int(p.iterations),
                    "cost": float(p.cost), "solve_time_s": float(p.solve_time_s), "converged": bool(p.converged),
                    "nodes": int(p.x.shape[0]), "dt_s": float(p.dt), "stored": bool(p.stored)}}


def reset(p: OptimalParams) -> None:
    """No torque held yet."""
    p.held[:] = -1.0


CONTROLLER = ControlLaw(
    name="optimal",
    description="The optimum of SPEC section 9 (tip on the path, least vibration energy, small torque about gravity), "
                "solved by Crocoddyl before the run, applied with its feedback gains (the benchmark's ceiling)",
    kind="torque",
    torque=torque,
    prepare=prepare,
    report=report,
    reset=reset,
    gains=GAINS,
    tracks_exactly=False,  # the tip is held to the path by a cost, not a constraint
    respects_limits=False,  # the planned torques keep the torque limits (box-FDDP); the feedback about them may not
)
