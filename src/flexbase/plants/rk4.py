"""Classical fourth-order Runge-Kutta on eq. (1) with the torque held constant."""

import numpy as np
from numba import njit


@njit(cache=True)
def rk4(forward, p, x, tau, dt, substeps):
    """Advance state ``x`` (2 nv,) by ``dt`` [s] in ``substeps`` RK4 steps under constant ``tau``.

    Parameters
    ----------
    forward : callable
        ``forward(x, tau, p) -> acc (nv,)``, the forward dynamics.

    Returns
    -------
    x_next : ndarray, shape (2 nv,)
    acc : ndarray, shape (nv,)
        Accelerations at the start of the step.
    """
    nv = x.shape[0] // 2
    h = dt / substeps
    acc0 = np.empty(nv)
    k = np.empty((4, 2 * nv))
    for s in range(substeps):
        xs = x
        for stage in range(4):
            a = forward(xs, tau, p)
            if s == 0 and stage == 0:
                acc0[:] = a
            k[stage, :nv] = xs[nv:]
            k[stage, nv:] = a
            if stage < 3:
                xs = x + (h if stage == 2 else 0.5 * h) * k[stage]
        x = x + (h / 6.0) * (k[0] + 2.0 * k[1] + 2.0 * k[2] + k[3])
    return x, acc0
