"""Classical fourth-order Runge-Kutta on eq. (1) with the torque held constant."""

import numpy as np

from .._jit import specialize, unbound

#: The forward dynamics ``forward(x, tau, p, out) -> out`` that :func:`_rk4_step` integrates, bound by :func:`make_rk4`.
forward = unbound


def rk4_params(model_params, nv: int, substeps: int) -> tuple:
    """The parameters of a :func:`make_rk4` step: the model's, ``substeps``, and the step's scratch arrays.

    The scratch arrays are the stage slopes (4, 2 nv), the stage state (2 nv,), one acceleration (nv,), and
    the two results (2 nv,) and (nv,), which every step overwrites.
    """
    return (model_params, substeps, np.empty((4, 2 * nv)), np.empty(2 * nv), np.empty(nv), np.empty(2 * nv),
            np.empty(nv))


def _rk4_step(x, tau, dt, params):
    """Advance state ``x`` (2 nv,) by ``dt`` [s] under constant ``tau`` (n,); ``params`` from :func:`rk4_params`.

    Returns the new state and the accelerations (nv,) at the start of the step, in the step's scratch arrays
    (the next step overwrites them; ``x`` may be the previous step's result).  Allocates nothing, so numba
    prunes the reference counts of its arguments.  ``forward(x, tau, p, out) -> out`` is bound by
    :func:`make_rk4`.
    """
    p, substeps, slopes, xs, a, x_next, acc0 = params
    size = x.shape[0]
    nv = size // 2
    h = dt / substeps
    for j in range(size):
        x_next[j] = x[j]
    for s in range(substeps):
        for j in range(size):
            xs[j] = x_next[j]
        for stage in range(4):
            forward(xs, tau, p, a)
            if s == 0 and stage == 0:
                for j in range(nv):
                    acc0[j] = a[j]
            for j in range(nv):
                slopes[stage, j] = xs[nv + j]
                slopes[stage, nv + j] = a[j]
            if stage < 3:
                c = h if stage == 2 else 0.5 * h
                for j in range(size):
                    xs[j] = x_next[j] + c * slopes[stage, j]
        for j in range(size):
            x_next[j] += (h / 6.0) * (slopes[0, j] + 2.0 * slopes[1, j] + 2.0 * slopes[2, j] + slopes[3, j])
    return x_next, acc0


def make_rk4(forward, compiled: bool):
    """A plant step ``step(x, tau, dt, params) -> (x_next, acc)`` integrating ``forward`` by RK4.

    Parameters
    ----------
    forward : callable
        ``forward(x, tau, p, out) -> out`` (accelerations (nv,) into ``out``); compiled when ``compiled`` is true.
    compiled : bool
        Compile the step (numba, cached on disk) or run it as Python.
    """
    return specialize(_rk4_step, compiled, forward=forward)
