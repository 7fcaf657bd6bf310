"""References for the tip: the paper's quintic rest-to-rest straight line."""

import numpy as np
from numba import njit


@njit(cache=True)
def quintic(s):
    """Quintic rest-to-rest time scaling and its first two derivatives at s = t/T in [0, 1].

    Returns ``(sigma, dsigma/ds, d2sigma/ds2)`` with sigma(0) = 0, sigma(1) = 1
    and zero first and second derivatives at both ends.
    """
    if s <= 0.0:
        return 0.0, 0.0, 0.0
    if s >= 1.0:
        return 1.0, 0.0, 0.0
    s2 = s * s
    s3 = s2 * s
    return (
        10.0 * s3 - 15.0 * s3 * s + 6.0 * s3 * s2,
        30.0 * s2 - 60.0 * s3 + 30.0 * s3 * s,
        60.0 * s - 180.0 * s2 + 120.0 * s3,
    )


@njit(cache=True)
def line_reference(t, params):
    """Desired tip position, velocity and acceleration on a straight line at time ``t``.

    Parameters
    ----------
    t : float
        Time [s]; the end point is held for t > T.
    params : tuple
        ``(p0 (m,), displacement (m,), T)``: start [m], displacement [m], duration [s].

    Returns
    -------
    p, v, a : ndarray, shape (m,)
        [m], [m/s], [m/s^2].
    """
    p0, d, T = params
    sigma, ds, dds = quintic(t / T)
    return p0 + sigma * d, (ds / T) * d, (dds / (T * T)) * d


def line_params(p0, displacement, duration) -> tuple:
    """The parameter tuple of :func:`line_reference`."""
    return (np.asarray(p0, dtype=float).copy(), np.asarray(displacement, dtype=float).copy(), float(duration))
