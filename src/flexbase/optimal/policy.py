"""The closed-loop policy of an optimal solution: each node's feedback torque, held over its interval.

Compiled and free of Crocoddyl, so that the controllers' compiled torque functions can call it
(:mod:`flexbase.optimal.law`).
"""

from __future__ import annotations

import numpy as np

from .._jit import jit


class Policy:
    """A solution (:class:`~flexbase.optimal.solve.OcpSolution`) in closed loop: each node's torque, held.

    At the first control sample in the interval of node i (its time t_i when the grid is a whole multiple
    of the control step) the torque ``tau_i + K_i (x_i - x)`` is computed from the measured state and
    then held until the next node (:func:`held_torque`): the gains K_i are those of a torque held over the
    node's interval (Crocoddyl's Riccati pass), so the feedback acts at the grid's rate.
    """

    def __init__(self, solution):
        self.solution = solution
        self.held = np.full(solution.tau.shape[1] + 1, -1.0)

    def torque(self, t: float, x: np.ndarray) -> np.ndarray:
        """The torque (n,) [N m] at time ``t`` [s] and measured state ``x`` (2 nv,)."""
        s = self.solution
        return held_torque(float(t), np.asarray(x, dtype=float), s.t[0], s.dt, s.x, s.tau, s.K, self.held)


@jit
def held_torque(t, x, t0, dt, xs, taus, K, held):
    """The torque (n,) [N m] of the policy of :class:`Policy` at time ``t`` [s] and measured state ``x``.

    ``xs`` (N + 1, 2 nv), ``taus`` (N, n), ``K`` (N, n, 2 nv): the solution on the nodes t0 + i dt;
    ``held`` (n + 1,): the node whose torque is held (-1: none yet), then that torque; updated in place.
    """
    last = taus.shape[0] - 1
    i = min(max(int(np.floor((t - t0) / dt + 1e-9)), 0), last)
    n = taus.shape[1]
    if held[0] != i:
        held[0] = i
        for r in range(n):
            acc = taus[i, r]
            for c in range(x.shape[0]):
                acc += K[i, r, c] * (xs[i, c] - x[c])
            held[1 + r] = acc
    return held[1:].copy()
