"""Compiled dynamics of a planar chain: the fast special path for :class:`PlanarChain` robots.

Pinocchio (:mod:`flexbase.dynamics.pinocchio`) is the reference; ``tests/dynamics/test_planar.py``
holds every term computed here equal to it to 1e-10.  The chain is small
enough that the terms follow from Kane's form of the equations of motion,

    M = sum_i m_i Jv_i^T Jv_i + I_i jw_i jw_i^T,   c = sum_i m_i Jv_i^T (Jv_i' v),

with Jv_i the Jacobian of link i's centre of mass and jw_i its (constant)
angular-velocity row; there is no gyroscopic term in the plane.

State layout (all functions): ``x = [xi (k), q (n), vb (k), dq (n)]``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .._jit import jit
from ..structs import Terms
from .linalg import cholesky_solve_inplace

if TYPE_CHECKING:  # a type in a signature only: the compiled code does not depend on it (flexbase._jit)
    from ..robots.model import Robot


class PlanarParams(NamedTuple):
    """The planar chain that the compiled functions take, built by :func:`planar_params`, and their scratch arrays.

    One flat structure (no nested tuple): numba increfs every array of a tuple each time a variable holds it, so
    the per-step functions take it once and hand its arrays, not the tuple, to their helpers.

    Attributes
    ----------
    base_axes : ndarray, shape (k, 2)
        Unit directions of the base's translations.
    base_mass : float
        Platform mass [kg].
    link_lengths, link_masses, link_com, link_inertia : ndarray, shape (n,)
        [m], [kg], joint to centre of mass [m], about the centre of mass [kg m^2].
    K_b, D_b : ndarray, shape (k, k)
        Base stiffness [N/m] and damping [N s/m].
    D_m : ndarray, shape (n,)
        Joint damping [N m s/rad].
    cos, sin, w, pos, jac, jdv, M, com, Jc, Jcdv : ndarray
        Scratch (:data:`WORK_FIELDS`), overwritten by every call: the link angles' cosines, sines and rates (n,),
        one point's position (2,), Jacobian (2, nv) and drift (2,), the mass matrix (nv, nv), and the arm CoM's
        terms (3,), (3, nv), (3,) that :func:`planar_forward` computes and does not return.
    """

    base_axes: np.ndarray
    base_mass: float
    link_lengths: np.ndarray
    link_masses: np.ndarray
    link_com: np.ndarray
    link_inertia: np.ndarray
    K_b: np.ndarray
    D_b: np.ndarray
    D_m: np.ndarray
    cos: np.ndarray
    sin: np.ndarray
    w: np.ndarray
    pos: np.ndarray
    jac: np.ndarray
    jdv: np.ndarray
    M: np.ndarray
    com: np.ndarray
    Jc: np.ndarray
    Jcdv: np.ndarray


#: The number of scratch fields that end :class:`PlanarParams` (from ``cos`` on).
WORK_FIELDS = len(PlanarParams._fields) - PlanarParams._fields.index("cos")


@jit
def planar_work(k, n):
    """Fresh scratch arrays (the last :data:`WORK_FIELDS` fields of :class:`PlanarParams`) for ``n`` links on ``k``
    base directions."""
    nv = k + n
    return (np.empty(n), np.empty(n), np.empty(n), np.empty(2), np.empty((2, nv)), np.empty(2), np.empty((nv, nv)),
            np.empty(3), np.empty((3, nv)), np.empty(3))


@jit
def planar_with_work(fields):
    """:class:`PlanarParams` from its fields but the scratch ones, with fresh scratch arrays."""
    return PlanarParams(*fields, *planar_work(fields[0].shape[0], fields[2].shape[0]))


def planar_params(robot: Robot) -> PlanarParams:
    """The compiled functions' parameters for a :class:`PlanarChain` robot."""
    c = robot.planar
    chain = (
        np.ascontiguousarray(c.base_axes, dtype=float),
        float(c.base_mass),
        c.link_lengths.astype(float),
        c.link_masses.astype(float),
        c.link_com.astype(float),
        c.link_inertia.astype(float),
        np.ascontiguousarray(robot.K_b, dtype=float),
        np.ascontiguousarray(robot.D_b, dtype=float),
        robot.D_m.astype(float),
    )
    return PlanarParams(*chain, *planar_work(robot.k, robot.n))


@jit(inline="always")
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


@jit(inline="always")
def _absolute(x, k, n, cos, sin, w):
    """Cosine and sine of the absolute link angles and the links' angular velocities [rad/s], into (n,) arrays."""
    phi = 0.0
    rate = 0.0
    for i in range(n):
        phi += x[k + i]
        rate += x[2 * k + n + i]
        cos[i] = np.cos(phi)
        sin[i] = np.sin(phi)
        w[i] = rate


@jit(inline="always")
def _chain(x, axes, base_mass, lengths, masses, com_d, inertia, cos, sin, w, pos, jac, jdv, M, c, com, Jc, Jcdv):
    """One pass over the links: M (nv, nv), c (nv,) and the arm's CoM terms, in place.

    The chain's arrays and the scratch ``cos`` ... ``jdv`` are :class:`PlanarParams`'s fields (given one by one:
    see its docstring); ``com`` (3,), ``Jc`` (3, nv), ``Jcdv`` (3,) receive the arm's centre of mass, its
    Jacobian and drift.  Leaves the link angles in ``cos``, ``sin``, ``w``.
    """
    k = axes.shape[0]
    n = lengths.shape[0]
    nv = k + n
    _absolute(x, k, n, cos, sin, w)
    for a in range(k):
        for b in range(k):
            M[a, b] = base_mass * (axes[a, 0] * axes[b, 0] + axes[a, 1] * axes[b, 1])
        for b in range(k, nv):
            M[a, b] = 0.0
    for a in range(k, nv):
        for b in range(nv):
            M[a, b] = 0.0
    c[:] = 0.0
    com[:] = 0.0
    Jc[:] = 0.0
    Jcdv[:] = 0.0
    total = 0.0
    for i in range(n):
        total += masses[i]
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
        f = mi / total
        for r in range(2):
            com[r] += f * pos[r]
            Jcdv[r] += f * jdv[r]
            for a in range(cols):
                Jc[r, a] += f * jac[r, a]
    for a in range(nv):
        for b in range(a):
            M[a, b] = M[b, a]


@jit
def planar_terms(x, p):
    """Every term the controllers and the logger need, at state ``x``; every array freshly allocated.

    Returns
    -------
    Terms
        :class:`flexbase.structs.Terms` with m = 2 (the tip's x, y; no gravity in the plane).
    """
    axes, lengths = p.base_axes, p.link_lengths
    n = lengths.shape[0]
    nv = axes.shape[0] + n
    M = np.empty((nv, nv))
    nle = np.empty(nv)
    com = np.zeros(3)
    Jc = np.zeros((3, nv))
    Jcdv = np.zeros(3)
    _chain(x, axes, p.base_mass, lengths, p.link_masses, p.link_com, p.link_inertia, p.cos, p.sin, p.w, p.pos, p.jac,
           p.jdv, M, nle, com, Jc, Jcdv)
    tip = np.empty(2)
    Jt = np.empty((2, nv))
    Jtdv = np.empty(2)
    _point(axes, lengths, p.cos, p.sin, p.w, x, n - 1, lengths[n - 1], tip, Jt, Jtdv)
    return Terms(M, nle, Jt, Jtdv, tip, com, Jc, Jcdv)


@jit(inline="always")
def net_force(x, tau, bias, K_b, D_b, D_m, out):
    """The generalized force ``[0; tau] - bias - [K_b xi + D_b vb; D_m dq]`` (nv,) [N, N m] into ``out``.

    ``bias`` (nv,) holds the bias forces (it may be ``out`` itself: each entry is read before it is written).
    """
    k = K_b.shape[0]
    nv = x.shape[0] // 2
    for i in range(nv):
        s = -bias[i]
        if i < k:
            for j in range(k):
                s -= K_b[i, j] * x[j] + D_b[i, j] * x[nv + j]
        else:
            s += tau[i - k] - D_m[i - k] * x[nv + i]
        out[i] = s


@jit(inline="always")
def planar_forward(x, tau, p, out):
    """Forward dynamics of eq. (1): accelerations [ab; ddq] (nv,) for arm torques ``tau`` (n,) [N m], into ``out``.

    Allocates nothing (numba then prunes the reference counts of its arguments); returns ``out``.
    """
    _chain(x, p.base_axes, p.base_mass, p.link_lengths, p.link_masses, p.link_com, p.link_inertia, p.cos, p.sin, p.w,
           p.pos, p.jac, p.jdv, p.M, out, p.com, p.Jc, p.Jcdv)
    net_force(x, tau, out, p.K_b, p.D_b, p.D_m, out)
    cholesky_solve_inplace(p.M, out)
    return out
