"""Classical fourth-order Runge-Kutta on eq. (1) with the torque held constant."""

import numpy as np

from .._jit import specialize


def _rk4_step(x, tau, dt, params):
    """Advance state ``x`` (2 nv,) by ``dt`` [s] under constant ``tau`` (n,); ``params = (p, substeps)``.

    Returns the new state and the accelerations (nv,) at the start of the step.
    ``forward(x, tau, p) -> acc (nv,)`` is bound by :func:`make_rk4`.
    """
    p, substeps = params
    size = x.shape[0]
    nv = size // 2
    h = dt / substeps
    acc0 = np.empty(nv)
    k = np.empty((4, size))
    xs = np.empty(size)
    x = x.copy()
    for s in range(substeps):
        xs[:] = x
        for stage in range(4):
            a = forward(xs, tau, p)  # noqa: F821 (bound by specialize)
            if s == 0 and stage == 0:
                acc0[:] = a
            k[stage, :nv] = xs[nv:]
            k[stage, nv:] = a
            if stage < 3:
                c = h if stage == 2 else 0.5 * h
                for j in range(size):
                    xs[j] = x[j] + c * k[stage, j]
        for j in range(size):
            x[j] += (h / 6.0) * (k[0, j] + 2.0 * k[1, j] + 2.0 * k[2, j] + k[3, j])
    return x, acc0


def make_rk4(forward, compiled: bool):
    """A plant step ``step(x, tau, dt, (p, substeps)) -> (x_next, acc)`` integrating ``forward`` by RK4.

    Parameters
    ----------
    forward : callable
        ``forward(x, tau, p) -> acc (nv,)``; compiled when ``compiled`` is true.
    compiled : bool
        Compile the step (numba, cached on disk) or run it as Python.
    """
    return specialize(_rk4_step, compiled, forward=forward)
