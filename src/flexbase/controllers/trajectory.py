"""References for the tip: the paper's quintic rest-to-rest straight line, on real or warped time."""

import numpy as np

from .._jit import jit
from .nullspace import self_motion_coupling


@jit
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


@jit
def _on_line(p0, d, T, tau, tau_dot, tau_ddot):
    """Point, velocity and acceleration of the quintic line at virtual time ``tau`` with rate ``tau_dot``,
    ``tau_ddot``."""
    sigma, ds, dds = quintic(tau / T)
    return p0 + sigma * d, (ds * tau_dot / T) * d, (dds * tau_dot * tau_dot / (T * T) + ds * tau_ddot / T) * d


@jit
def line_reference(t, z, terms, k, params):
    """Desired tip position, velocity and acceleration on a straight line at time ``t`` (the paper's timing).

    Every reference has this signature: the loop passes the planner state
    ``z`` and the model terms at the sample, and keeps the returned next state.

    Parameters
    ----------
    t : float
        Time [s]; the end point is held for t > T.
    z : ndarray, shape (2,)
        Planner state (virtual time [s], its rate); unused here, returned as is.
    terms : Terms
        The model terms at the sample (:class:`flexbase.structs.Terms`); unused here.
    k : int
        Number of base directions.
    params : tuple
        ``(p0 (m,), displacement (m,), T)``: start [m], displacement [m], duration [s].

    Returns
    -------
    p, v, a : ndarray, shape (m,)
        [m], [m/s], [m/s^2].
    z_next : ndarray, shape (2,)
        The planner state at the next sample.
    """
    p0, d, T = params
    p, v, a = _on_line(p0, d, T, t, 1.0, 0.0)
    return p, v, a, z


@jit
def warped_line_reference(t, z, terms, k, params):
    """The same line and quintic, run on a virtual time whose rate follows the base coupling of the self-motion.

    With kappa the coupling index of :func:`flexbase.controllers.nullspace.self_motion_coupling`
    (0 at det J_vs = 0), the rate of the virtual time tau relaxes to

        f(kappa) = f_min + (1 - f_min) kappa^2 / (kappa^2 + rho^2),
        f_eff = f + (1 - f) min(1, (t - tau) / B)^2,
        tau'' = omega (f_eff - tau'),

    so the tip is on the geometric path at every instant, slows down where the
    self-motion cannot act on the base, and the reference acceleration is the
    exact derivative of the reference velocity (tau'' is known at the sample).
    The lag t - tau is held below the budget B (the rate returns to 1 as the
    lag approaches it), so the end point is reached by about T + B.

    Parameters
    ----------
    t : float
        Time [s].
    z : ndarray, shape (2,)
        (tau [s], tau' [-]); tau, tau' are integrated exactly over the sample with tau'' held.
    terms : Terms
        The model terms at the sample (:class:`flexbase.structs.Terms`).
    k : int
        Number of base directions.
    params : tuple
        ``(p0 (m,), displacement (m,), T [s], dt [s], rho [-], f_min [-], omega [1/s], B [s])``.

    Returns
    -------
    p, v, a : ndarray, shape (m,)
        [m], [m/s], [m/s^2].
    z_next : ndarray, shape (2,)
    """
    p0, d, T, dt, rho, f_min, omega, budget = params
    _, _, kappa = self_motion_coupling(np.ascontiguousarray(terms.Jt[:, k:]), np.ascontiguousarray(terms.M[:k, k:]))
    f = f_min + (1.0 - f_min) * kappa * kappa / (kappa * kappa + rho * rho)
    tau, tau_dot = z[0], z[1]
    lag = min(1.0, max(0.0, (t - tau) / budget))
    tau_ddot = omega * (f + (1.0 - f) * lag * lag - tau_dot)
    p, v, a = _on_line(p0, d, T, tau, tau_dot, tau_ddot)
    z_next = np.array([tau + tau_dot * dt + 0.5 * tau_ddot * dt * dt, tau_dot + tau_ddot * dt])
    return p, v, a, z_next


def line(p0, displacement, duration, dt=None) -> tuple:
    """``(line_reference, params)``: the paper's quintic straight line from ``p0`` (m,) [m] by ``displacement`` (m,)
    [m] over ``duration`` [s] (``dt``, the control step [s], is not read)."""
    return line_reference, (
        np.asarray(p0, dtype=float).copy(),
        np.asarray(displacement, dtype=float).copy(),
        float(duration),
    )


#: Coupling-warped timing (see :func:`warped_line_reference`): rho [-], f_min [-], omega [1/s], lag budget B [s];
#: chosen by the rule in README "Beyond the paper".
WARP = (0.2, 0.5, 5.0, 0.8)


def warped_line(p0, displacement, duration, dt, warp=WARP) -> tuple:
    """``(warped_line_reference, params)``: the line of :func:`line` on the coupling-warped virtual time (control step
    ``dt`` [s])."""
    _, (p, d, T) = line(p0, displacement, duration)
    return warped_line_reference, (p, d, T, float(dt), *map(float, warp))


def warped(scenario, p0, modes=None) -> tuple:
    """The reference factory (``reference(scenario, p0, modes)``) of :func:`warped_line` on the scenario's line."""
    return warped_line(p0, scenario.displacement, scenario.duration, scenario.dt)
