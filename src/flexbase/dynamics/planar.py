"""Compiled dynamics of a planar chain: the fast special path for :class:`PlanarChain` robots.

Pinocchio (:mod:`flexbase.dynamics.pinocchio`) is the reference; ``tests/test_planar.py``
holds every term computed here equal to it to 1e-10.  The chain is small
enough that the terms follow from Kane's form of the equations of motion,

    M = sum_i m_i Jv_i^T Jv_i + I_i jw_i jw_i^T,   c = sum_i m_i Jv_i^T (Jv_i' v),

with Jv_i the Jacobian of link i's centre of mass and jw_i its (constant)
angular-velocity row; there is no gyroscopic term in the plane.

State layout (all functions): ``x = [xi (k), q (n), vb (k), dq (n)]``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..robots.model import Robot
from ..structs import Terms
from .linalg import spd_solve


def planar_params(robot: Robot) -> tuple:
    """The parameter tuple that the compiled functions take.

    Returns
    -------
    tuple
        ``(base_axes (k, 2), base_mass (1,), link_lengths (n,), link_masses (n,),
        link_com (n,), link_inertia (n,), K_b (k, k), D_b (k, k), D_m (n,))``.
    """
    c = robot.planar
    return (
        np.ascontiguousarray(c.base_axes),
        np.array([c.base_mass]),
        c.link_lengths.copy(),
        c.link_masses.copy(),
        c.link_com.copy(),
        c.link_inertia.copy(),
        np.ascontiguousarray(robot.K_b),
        np.ascontiguousarray(robot.D_b),
        robot.D_m.copy(),
    )


@njit(cache=True)
def _point(axes, lengths, cos, sin, w, x, link, dist, pos, jac, jdv):
    """Position (2,), Jacobian (2, nv) and velocity-product acceleration J'v (2,) of a point on a link.

    The point lies ``dist`` along link ``link`` from its joint; the results
    are written into ``pos``, ``jac`` and ``jdv``.
    """
    k = axes.shape[0]
    pos[:] = 0.0
    jac[:] = 0.0
    jdv[:] = 0.0
    for j in range(k):
        pos[0] += x[j] * axes[j, 0]
        pos[1] += x[j] * axes[j, 1]
        jac[0, j] = axes[j, 0]
        jac[1, j] = axes[j, 1]
    cx = 0.0
    cy = 0.0
    for j in range(link, -1, -1):
        d = dist if j == link else lengths[j]
        c = cos[j]
        s = sin[j]
        pos[0] += d * c
        pos[1] += d * s
        cx -= d * s
        cy += d * c
        jac[0, k + j] = cx
        jac[1, k + j] = cy
        jdv[0] -= d * w[j] ** 2 * c
        jdv[1] -= d * w[j] ** 2 * s


@njit(cache=True)
def _absolute(x, k, n):
    """Cosine and sine of the absolute link angles (n,) and the links' angular velocities (n,) [rad/s]."""
    cos = np.empty(n)
    sin = np.empty(n)
    w = np.empty(n)
    phi = 0.0
    rate = 0.0
    for i in range(n):
        phi += x[k + i]
        rate += x[2 * k + n + i]
        cos[i] = np.cos(phi)
        sin[i] = np.sin(phi)
        w[i] = rate
    return cos, sin, w


@njit(cache=True)
def _chain(x, p, with_com):
    """One pass over the links: M (nv, nv), c (nv,) and, if ``with_com``, the arm's CoM terms.

    Returns ``(M, c, cos, sin, w, com (3,), Jc (3, nv), Jcdv (3,))``; the CoM
    terms are empty (size 0) when ``with_com`` is false.
    """
    axes, base_mass, lengths, masses, com_d, inertia = p[0], p[1], p[2], p[3], p[4], p[5]
    k = axes.shape[0]
    n = lengths.shape[0]
    nv = k + n
    cos, sin, w = _absolute(x, k, n)
    M = np.zeros((nv, nv))
    for a in range(k):
        for b in range(k):
            M[a, b] = base_mass[0] * (axes[a, 0] * axes[b, 0] + axes[a, 1] * axes[b, 1])
    c = np.zeros(nv)
    size = 3 if with_com else 0  # the arm's CoM terms, or empty arrays when they are not wanted
    com = np.zeros(size)
    Jc = np.zeros((size, nv))
    Jcdv = np.zeros(size)
    total = masses.sum()
    pos = np.empty(2)
    jac = np.empty((2, nv))
    jdv = np.empty(2)
    for i in range(n):
        _point(axes, lengths, cos, sin, w, x, i, com_d[i], pos, jac, jdv)
        mi = masses[i]
        cols = k + i + 1  # columns beyond it are zero
        for a in range(cols):
            c[a] += mi * (jac[0, a] * jdv[0] + jac[1, a] * jdv[1])
            for b in range(a, cols):
                M[a, b] += mi * (jac[0, a] * jac[0, b] + jac[1, a] * jac[1, b])
        for a in range(i + 1):
            for b in range(a, i + 1):
                M[k + a, k + b] += inertia[i]
        if with_com:
            f = mi / total
            for r in range(2):
                com[r] += f * pos[r]
                Jcdv[r] += f * jdv[r]
                for a in range(cols):
                    Jc[r, a] += f * jac[r, a]
    for a in range(nv):
        for b in range(a):
            M[a, b] = M[b, a]
    return M, c, cos, sin, w, com, Jc, Jcdv


@njit(cache=True)
def planar_mass_bias(x, p):
    """Mass matrix M (nv, nv) and bias forces c (nv,) (Coriolis and centrifugal) [SI]."""
    M, c = _chain(x, p, False)[:2]
    return M, c


@njit(cache=True)
def planar_terms(x, p):
    """Every term the controllers and the logger need, at state ``x``.

    Returns
    -------
    Terms
        :class:`flexbase.structs.Terms` with m = 2 (the tip's x, y; no gravity in the plane).
    """
    axes, lengths = p[0], p[2]
    n = lengths.shape[0]
    nv = axes.shape[0] + n
    M, nle, cos, sin, w, com, Jc, Jcdv = _chain(x, p, True)
    tip = np.empty(2)
    Jt = np.empty((2, nv))
    Jtdv = np.empty(2)
    _point(axes, lengths, cos, sin, w, x, n - 1, lengths[n - 1], tip, Jt, Jtdv)
    return Terms(M, nle, Jt, Jtdv, tip, com, Jc, Jcdv)


@njit(cache=True)
def passive_force(x, K_b, D_b, D_m):
    """Generalized passive force -[K_b xi + D_b vb; D_m dq] (nv,) [N, N m]."""
    k = K_b.shape[0]
    nv = x.shape[0] // 2
    f = np.empty(nv)
    for i in range(k):
        s = 0.0
        for j in range(k):
            s += K_b[i, j] * x[j] + D_b[i, j] * x[nv + j]
        f[i] = -s
    for i in range(k, nv):
        f[i] = -D_m[i - k] * x[nv + i]
    return f


@njit(cache=True)
def planar_forward(x, tau, p):
    """Forward dynamics of eq. (1): accelerations [ab; ddq] (nv,) for arm torques ``tau`` (n,) [N m]."""
    M, c = planar_mass_bias(x, p)
    f = passive_force(x, p[6], p[7], p[8])
    k = p[0].shape[0]
    for i in range(f.shape[0]):
        f[i] -= c[i]
        if i >= k:
            f[i] += tau[i - k]
    return spd_solve(M, f)
