"""References for the tip: every path as a piecewise quintic of time, shaped by impulses or run on a warped time.

A path type (:mod:`flexbase.loop.paths`) gives its reference as a :class:`Plan`: a piecewise polynomial of
degree <= 5 in time, C2 (position, velocity and acceleration continuous), from the tip's start at rest to its
end at rest, built with scipy's interpolators (:func:`plan_of`).  The loop evaluates it through one of two
compiled references of the same signature ``ref(t, z, terms, k, params) -> (p, v, a, z_next)``:

* :func:`path_reference`: ``sum_j A_j plan(t - t_j)``, the plan itself (the one impulse (0, 1)) or the
  whole plan convolved with the impulses of an input shaper (:mod:`flexbase.controllers.input_shaping`);
* :func:`warped_reference`: the plan on a virtual time whose rate follows the base coupling of the
  self-motion (``pinv-bvs-sd-replan``).

The pose task (m = 6): a plan's last three components are the rotation vector psi of the tip orientation
relative to its start (R = exp3(psi) R0, world frame; :func:`flexbase.dynamics.linalg.exp3`).  The
references return psi with the world-frame angular velocity omega = J_l(psi) psi' and acceleration omega'
in place of psi', psi'' (:func:`rotation_rates`): what the task error and the angular rows of the tip
Jacobian are in.  A straight line's rotation vector sigma Phi keeps its axis, so there omega = psi'.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._jit import jit
from .nullspace import self_motion_coupling

#: Pieces of a plan are polynomials of this many coefficients (degree 5).
ORDER = 6


def at_rest(width: int) -> tuple:
    """scipy's boundary conditions (``make_interp_spline``'s ``bc_type``) of an interpolating spline of ``width``
    components at rest at both ends (zero first and second derivatives): a degree-5 spline is then C2 and starts
    and stops without a jump in acceleration."""
    zero = np.zeros(width)
    return [(1, zero), (2, zero)], [(1, zero), (2, zero)]


class Plan(NamedTuple):
    """A path's reference as a piecewise polynomial of time.

    Attributes
    ----------
    breaks : ndarray, shape (S,)
        Start of each piece [s], increasing, ``breaks[0] = 0``.
    coeffs : ndarray, shape (S, 6, m)
        ``coeffs[s, d]`` multiplies ``(t - breaks[s])^d`` on ``[breaks[s], breaks[s + 1])`` [m/s^d (, rad/s^d)].
        The last piece holds from ``breaks[-1]`` on and is constant (the end at rest); before 0 the first
        piece's value holds (the start at rest).
    """

    breaks: np.ndarray
    coeffs: np.ndarray

    @property
    def end_time(self) -> float:
        """When the plan reaches its end point [s]."""
        return float(self.breaks[-1])

    @property
    def end(self) -> np.ndarray:
        """The end point (m,)."""
        return self.coeffs[-1, 0].copy()

    def __call__(self, t) -> np.ndarray:
        """The plan's values at the times ``t`` (N,) [s]: (N, m) (what :func:`plan_at` gives, in Python)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        s = np.clip(np.searchsorted(self.breaks, t, side="right") - 1, 0, len(self.breaks) - 1)
        u = np.where(t < self.breaks[0], 0.0, t - self.breaks[s])
        powers = u[:, None] ** np.arange(ORDER)[None, :]
        return np.einsum("nd,ndm->nm", powers, self.coeffs[s])


def plan_of(pieces, end=None) -> Plan:
    """The :class:`Plan` of a scipy piecewise polynomial of degree <= 5 (a ``PPoly``, or a ``BSpline`` or ``BPoly``
    that converts to one), vector-valued (m components); zero-length pieces are dropped.

    ``end`` (m,): the end point held from the last break on (default: the polynomial's value there).
    """
    from scipy.interpolate import BPoly, BSpline, PPoly

    if isinstance(pieces, BSpline):
        per_axis = [PPoly.from_spline(BSpline(pieces.t, pieces.c[:, j], pieces.k)) for j in range(pieces.c.shape[1])]
        x, c = per_axis[0].x, np.stack([p.c for p in per_axis], axis=-1)
    else:
        pp = PPoly.from_bernstein_basis(pieces) if isinstance(pieces, BPoly) else pieces
        x, c = pp.x, pp.c
    order = c.shape[0]
    if order > ORDER:
        raise ValueError(f"plan_of: degree {order - 1} > {ORDER - 1}")
    keep = np.flatnonzero(np.diff(x) > 0)
    coeffs = np.zeros((len(keep) + 1, ORDER, c.shape[2]))
    coeffs[:-1, :order] = np.transpose(c[::-1, keep], (1, 0, 2))  # scipy's highest degree first -> ours lowest first
    last = len(keep) - 1
    h = x[keep[last] + 1] - x[keep[last]]
    coeffs[-1, 0] = (coeffs[last] * (h ** np.arange(ORDER))[:, None]).sum(axis=0) if end is None else end
    breaks = np.concatenate([x[keep], [x[keep[last] + 1]]])
    return Plan(breaks - breaks[0], coeffs)


def hold_plan(p0) -> Plan:
    """The plan that keeps ``p0`` (m,)."""
    coeffs = np.zeros((1, ORDER, len(p0)))
    coeffs[0, 0] = p0
    return Plan(np.zeros(1), coeffs)


def line_plan(p0, displacement, duration) -> Plan:
    """The paper's straight line: ``p0 + sigma(t / T) d``, sigma the quintic rest-to-rest time scaling
    10 s^3 - 15 s^4 + 6 s^5, over ``duration`` T [s], then the end point."""
    p0, d, T = np.asarray(p0, dtype=float), np.asarray(displacement, dtype=float), float(duration)
    coeffs = np.zeros((2, ORDER, len(p0)))
    coeffs[0, 0] = p0
    coeffs[0, 3:] = np.array([10.0 / T**3, -15.0 / T**4, 6.0 / T**5])[:, None] * d[None, :]
    coeffs[1, 0] = p0 + d
    return Plan(np.array([0.0, T]), coeffs)


@jit
def plan_at(t, breaks, coeffs):
    """Value, first and second time derivatives (m,) each of the plan ``(breaks, coeffs)`` (:class:`Plan`) at ``t``
    [s] (before 0: the start at rest)."""
    m = coeffs.shape[2]
    p = np.empty(m)
    v = np.empty(m)
    a = np.empty(m)
    if t < breaks[0]:
        for i in range(m):
            p[i] = coeffs[0, 0, i]
            v[i] = 0.0
            a[i] = 0.0
        return p, v, a
    s = np.searchsorted(breaks, t, side="right") - 1
    u = t - breaks[s]
    for i in range(m):
        c0, c1, c2, c3, c4, c5 = (coeffs[s, 0, i], coeffs[s, 1, i], coeffs[s, 2, i], coeffs[s, 3, i],
                                  coeffs[s, 4, i], coeffs[s, 5, i])
        p[i] = c0 + u * (c1 + u * (c2 + u * (c3 + u * (c4 + u * c5))))
        v[i] = c1 + u * (2.0 * c2 + u * (3.0 * c3 + u * (4.0 * c4 + u * 5.0 * c5)))
        a[i] = 2.0 * c2 + u * (6.0 * c3 + u * (12.0 * c4 + u * 20.0 * c5))
    return p, v, a


#: Below this angle [rad] :func:`rotation_rates` takes its coefficients from their Taylor series.
SERIES_ANGLE = 0.05


@jit(inline="always")
def _cross(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@jit
def rotation_rates(psi, dpsi, ddpsi):
    """World-frame angular velocity and acceleration (3,) each of R(t) = exp3(psi(t)) R0.

    With theta = |psi| and the left Jacobian of SO(3),
    J_l(psi) x = x + alpha psi x x + beta psi x (psi x x), alpha = (1 - cos theta) / theta^2,
    beta = (theta - sin theta) / theta^3:

        omega  = J_l(psi) psi',
        omega' = J_l(psi) psi'' + (psi . psi') (alpha_r psi x psi' + beta_r psi x (psi x psi'))
                 + beta psi' x (psi x psi'),

    alpha_r = alpha'(theta) / theta, beta_r = beta'(theta) / theta (their Taylor series below
    :data:`SERIES_ANGLE`).

    Parameters
    ----------
    psi, dpsi, ddpsi : ndarray, shape (3,)
        The rotation vector [rad] and its first two time derivatives [rad/s, rad/s^2].
    """
    t2 = psi[0] * psi[0] + psi[1] * psi[1] + psi[2] * psi[2]
    if t2 < SERIES_ANGLE * SERIES_ANGLE:
        alpha = 0.5 - t2 / 24.0 + t2 * t2 / 720.0
        beta = 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0
        alpha_r = -1.0 / 12.0 + t2 / 180.0 - t2 * t2 / 6720.0
        beta_r = -1.0 / 60.0 + t2 / 1260.0 - t2 * t2 / 60480.0
    else:
        th = np.sqrt(t2)
        s, c = np.sin(th), np.cos(th)
        alpha = (1.0 - c) / t2
        beta = (th - s) / (t2 * th)
        alpha_r = (th * s - 2.0 * (1.0 - c)) / (t2 * t2)
        beta_r = (th * (1.0 - c) - 3.0 * (th - s)) / (t2 * t2 * th)
    pxd = _cross(psi, dpsi)
    pxpxd = _cross(psi, pxd)
    pxdd = _cross(psi, ddpsi)
    pxpxdd = _cross(psi, pxdd)
    dxpxd = _cross(dpsi, pxd)
    pd = psi[0] * dpsi[0] + psi[1] * dpsi[1] + psi[2] * dpsi[2]
    omega = np.empty(3)
    domega = np.empty(3)
    for i in range(3):
        omega[i] = dpsi[i] + alpha * pxd[i] + beta * pxpxd[i]
        domega[i] = (ddpsi[i] + alpha * pxdd[i] + beta * pxpxdd[i] + pd * (alpha_r * pxd[i] + beta_r * pxpxd[i])
                     + beta * dxpxd[i])
    return omega, domega


@jit(inline="always")
def _task_rates(p, v, a):
    """For the pose task (m = 6): the rotation part of ``v``, ``a`` turned from psi', psi'' into omega, omega'
    (:func:`rotation_rates`), in place."""
    if p.shape[0] == 6:
        omega, domega = rotation_rates(p[3:], v[3:], a[3:])
        for i in range(3):
            v[3 + i] = omega[i]
            a[3 + i] = domega[i]


@jit
def path_reference(t, z, terms, k, params):
    """Desired tip position, velocity and acceleration at time ``t``: the plan convolved with impulses.

    Every reference has this signature: the loop passes the reference state
    ``z`` and the model terms at the sample, and keeps the returned next state.

    Parameters
    ----------
    t : float
        Time [s].
    z : ndarray
        The reference state (:class:`flexbase.structs.LoopState`); unused here, returned as is.
    terms : Terms
        The model terms at the sample (:class:`flexbase.structs.Terms`); unused here.
    k : int
        Number of base directions.
    params : tuple
        ``(breaks (S,), coeffs (S, 6, m), times (J,), amplitudes (J,))``: the :class:`Plan` and the impulses
        (times [s], amplitudes summing to 1): the reference is ``sum_j A_j plan(t - t_j)``.

    Returns
    -------
    p, v, a : ndarray, shape (m,)
        [m], [m/s], [m/s^2] (pose task: then psi [rad], omega [rad/s], omega' [rad/s^2]).
    z_next : ndarray
        The reference state at the next sample.
    """
    breaks, coeffs, times, amps = params
    m = coeffs.shape[2]
    p = np.zeros(m)
    v = np.zeros(m)
    a = np.zeros(m)
    for j in range(times.shape[0]):
        pj, vj, aj = plan_at(t - times[j], breaks, coeffs)
        for i in range(m):
            p[i] += amps[j] * pj[i]
            v[i] += amps[j] * vj[i]
            a[i] += amps[j] * aj[i]
    _task_rates(p, v, a)
    return p, v, a, z


@jit
def warped_reference(t, z, terms, k, params):
    """The plan run on a virtual time whose rate follows the base coupling of the self-motion.

    With kappa the coupling index of :func:`flexbase.controllers.nullspace.self_motion_coupling`
    (0 at det J_vs = 0), the rate of the virtual time tau relaxes to

        f(kappa) = f_min + (1 - f_min) kappa^2 / (kappa^2 + rho^2),
        f_eff = f + (1 - f) min(1, (t - tau) / B)^2,
        tau'' = omega (f_eff - tau'),

    so the tip is on the geometric path at every instant (the plan at tau), slows down where the
    self-motion cannot act on the base, and the reference acceleration is the exact derivative of the
    reference velocity (tau'' is known at the sample): v = plan'(tau) tau', a = plan''(tau) tau'^2 +
    plan'(tau) tau''.  The lag t - tau is held below about B + (1 - f_min) / omega (the rate returns to
    1 as the lag approaches B), so the plan's end is reached by then after its own end.

    Parameters
    ----------
    t : float
        Time [s].
    z : ndarray
        The reference state: z[0] = tau [s], z[1] = tau' [-], integrated exactly over the sample with tau''
        held.
    terms : Terms
        The model terms at the sample (:class:`flexbase.structs.Terms`).
    k : int
        Number of base directions.
    params : tuple
        ``(breaks (S,), coeffs (S, 6, m), dt [s], rho [-], f_min [-], omega [1/s], B [s])``.

    Returns
    -------
    p, v, a : ndarray, shape (m,)
    z_next : ndarray
    """
    breaks, coeffs, dt, rho, f_min, omega, budget = params
    _, _, kappa = self_motion_coupling(np.ascontiguousarray(terms.Jt[:, k:]), np.ascontiguousarray(terms.M[:k, k:]))
    f = f_min + (1.0 - f_min) * kappa * kappa / (kappa * kappa + rho * rho)
    tau, tau_dot = z[0], z[1]
    lag = min(1.0, max(0.0, (t - tau) / budget))
    tau_ddot = omega * (f + (1.0 - f) * lag * lag - tau_dot)
    p, dp, ddp = plan_at(tau, breaks, coeffs)
    v = np.empty_like(p)
    a = np.empty_like(p)
    for i in range(p.shape[0]):
        v[i] = dp[i] * tau_dot
        a[i] = ddp[i] * tau_dot * tau_dot + dp[i] * tau_ddot
    _task_rates(p, v, a)
    z_next = z.copy()
    z_next[0] = tau + tau_dot * dt + 0.5 * tau_ddot * dt * dt
    z_next[1] = tau_dot + tau_ddot * dt
    return p, v, a, z_next


@jit
def target_reference(t, z, terms, k, params):
    """The desired tip given from outside for this sample (:meth:`flexbase.Controller.step`'s ``target``).

    Same signature as :func:`path_reference`; ``params = (p, v, a)``, (m,) each, the target itself:
    [m (, rad)], [m/s (, rad/s)], [m/s^2 (, rad/s^2)] (pose task: the rotation vector of the tip orientation
    relative to its start, the world-frame angular velocity and its rate, as every reference returns).  Nothing
    is copied or allocated.
    """
    p, v, a = params
    return p, v, a, z


class Reference(NamedTuple):
    """A compiled reference made for one run (a path type's plan, or a controller's reference factory).

    Attributes
    ----------
    fn : callable
        ``fn(t, z, terms, k, params) -> (p, v, a, z_next)``: :func:`path_reference`, :func:`warped_reference`.
    params : tuple
        Its parameters.
    delay : float
        The longest time [s] by which the reference may pass a point of the plan after the plan does: 0 for
        the plan itself, the last impulse's time for a shaped one, the lag bound for a warped one.  The
        waypoints' passing times are sought within it (:func:`flexbase.loop.paths.waypoint_errors`).
    """

    fn: object
    params: tuple
    delay: float


def plain(scenario, p0, modes, plan) -> Reference:
    """The reference factory of a path's own plan: ``plan()`` (a :class:`Plan`) tracked as it is."""
    made = plan()
    return Reference(path_reference, (made.breaks, made.coeffs, np.zeros(1), np.ones(1)), 0.0)


def outside(scenario, p0, modes, plan) -> Reference:
    """The reference factory of a target given at every step (:func:`target_reference`); its parameters, the start
    at rest, stand for the target each step passes instead."""
    m = len(p0)
    return Reference(target_reference, (np.array(p0, dtype=float), np.zeros(m), np.zeros(m)), 0.0)


#: Coupling-warped timing (see :func:`warped_reference`): rho [-], f_min [-], omega [1/s], lag budget B [s];
#: chosen by the rule in README "Beyond the paper".
WARP = (0.2, 0.5, 5.0, 0.8)


def warped(scenario, p0, modes, plan, warp=WARP) -> Reference:
    """The reference factory of the path's plan on the coupling-warped virtual time (:func:`warped_reference`)."""
    made = plan()
    rho, f_min, omega, budget = map(float, warp)
    return Reference(warped_reference, (made.breaks, made.coeffs, float(scenario.dt), rho, f_min, omega, budget),
                     budget + (1.0 - f_min) / omega)
