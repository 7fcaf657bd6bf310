"""det J_vs over configurations, and the self-motion manifold of a planar 3R arm.

With the base undeflected, the extended Jacobian is ``J_vs = [J; H_bm]``
(J the arm part of the tip Jacobian, H_bm the inertia coupling, both from
:func:`flexbase.dynamics.planar.planar_terms`).  ``det J_vs = 0`` with ``J`` of full
rank is an *algorithmic* singularity; ``det(J J^T) = 0`` a *kinematic* one.
For a base that only translates neither depends on the deflection, so the
values here are also those a run logs along its path.

A tip position ``p`` of a planar 3R arm is reached by a one-parameter family
of configurations, its self-motion manifold.  It is parametrised here by
``phi``, the absolute angle of link 3: the wrist sits at ``p - l3 (cos phi,
sin phi)`` and the 2R sub-arm reaches it with the elbow up or down.  The
usable ``phi`` form up to two intervals, found in closed form; at their ends
the two elbow solutions meet, so each interval gives one closed loop of
configurations (elbow up one way, elbow down back).  When every ``phi`` is
usable the elbow-up and elbow-down solutions are two separate loops.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar

from .._jit import jit
from ..dynamics.linalg import det_jvs, det_small, mm
from ..dynamics.planar import planar_params, planar_terms
from ..errors import FlexbaseError
from ..robots.model import Robot


def require_planar(robot: Robot, what: str, n: int | None = None) -> None:
    """Raise a one-line error unless ``robot`` is a planar chain with a square J_vs (and ``n`` joints if given)."""
    ok = robot.planar is not None and robot.k == robot.n - robot.m and (n is None or (robot.n == n and robot.k == 1))
    if not ok:
        need = (
            "a planar 3-link arm with one base direction (n = 3, k = 1)"
            if n
            else "a planar chain with k = n - 2 base directions"
        )
        raise FlexbaseError(f"robot: {what} needs {need}; {robot.name} has n = {robot.n}, k = {robot.k}")


@jit
def _measures(Q, k, p):
    n = Q.shape[1]
    out = np.empty((Q.shape[0], 2))
    x = np.zeros(2 * (k + n))
    for i in range(Q.shape[0]):
        x[k : k + n] = Q[i]
        terms = planar_terms(x, p)
        M, Jt = terms.M, terms.Jt
        J = np.ascontiguousarray(Jt[:, k:])
        out[i, 0] = det_jvs(J, np.ascontiguousarray(M[:k, k:]))
        out[i, 1] = det_small(mm(J, J.T))
    return out


def singularity_measures(robot: Robot, Q) -> tuple[np.ndarray, np.ndarray]:
    """det J_vs and det(J J^T) at joint configurations, base undeflected.

    Parameters
    ----------
    robot : Robot
        A planar chain with k = n - 2.
    Q : array_like, shape (N, n)
        Joint angles [rad].

    Returns
    -------
    det_jvs : ndarray, shape (N,)
        det J_vs [kg m^3 for paper-3r].
    det_jjt : ndarray, shape (N,)
        det(J J^T) [m^4]; zero at kinematic singularities.
    """
    require_planar(robot, "det J_vs maps")
    Q = np.ascontiguousarray(np.atleast_2d(np.asarray(Q, dtype=float)))
    out = _measures(Q, robot.k, planar_params(robot))
    return out[:, 0], out[:, 1]


def wrap(angle):
    """Angles wrapped to [-pi, pi) [rad]."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def arm_ik(lengths, tip, phi, elbow) -> np.ndarray:
    """Planar 3R configurations with the tip at ``tip`` and link 3 at absolute angle ``phi``.

    Parameters
    ----------
    lengths : (3,) link lengths [m]
    tip : (2,) tip position relative to joint 1 [m]
    phi : (N,) absolute angle of link 3 [rad]
    elbow : float or (N,) +1 (q2 >= 0) or -1 (q2 <= 0)

    Returns
    -------
    ndarray, shape (N, 3)
        Joint angles [rad], q1 and q3 wrapped to [-pi, pi).  Where the wrist
        is out of the 2R sub-arm's reach the elbow is stretched or folded.
    """
    l1, l2, l3 = lengths
    phi = np.asarray(phi, dtype=float)
    wx = tip[0] - l3 * np.cos(phi)
    wy = tip[1] - l3 * np.sin(phi)
    c2 = np.clip((wx**2 + wy**2 - l1**2 - l2**2) / (2 * l1 * l2), -1.0, 1.0)
    q2 = elbow * np.arccos(c2)
    q1 = np.arctan2(wy, wx) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
    return np.column_stack([wrap(q1), q2, wrap(phi - q1 - q2)])


def phi_intervals(lengths, tip) -> list[tuple[float, float]]:
    """The intervals [lo, hi] of link-3 angles phi [rad] at which the 3R arm reaches ``tip`` (m).

    Returns an empty list outside the workspace and ``[(-pi, pi)]`` with
    the elbow solutions never meeting (see :func:`self_motion`) when every
    phi is usable; hi - lo < 2 pi otherwise.
    """
    l1, l2, l3 = lengths
    rho = float(np.hypot(tip[0], tip[1]))
    theta = float(np.arctan2(tip[1], tip[0]))

    def cos_bound(reach):  # cos(phi - theta) on the circle |wrist| = reach
        num = rho**2 + l3**2 - reach**2
        return num / (2 * l3 * rho) if rho > 1e-12 else np.copysign(np.inf, num)

    c_out, c_in = cos_bound(l1 + l2), cos_bound(abs(l1 - l2))  # need c_out <= cos <= c_in
    if c_out > 1.0 or c_in < -1.0 or c_out >= c_in:
        return []
    a_out = np.pi if c_out <= -1.0 else float(np.arccos(c_out))
    a_in = 0.0 if c_in >= 1.0 else float(np.arccos(c_in))
    if a_in == 0.0 and a_out == np.pi:
        return [(-np.pi, np.pi)]
    if a_in == 0.0:
        return [(theta - a_out, theta + a_out)]
    if a_out == np.pi:
        return [(theta + a_in, theta + 2 * np.pi - a_in)]
    return [(theta + a_in, theta + a_out), (theta - a_out, theta - a_in)]


def self_motion(robot: Robot, tip, samples: int = 361) -> list[np.ndarray]:
    """The self-motion manifold of a tip position as closed loops of configurations.

    Parameters
    ----------
    robot : Robot
        A planar 3R arm (n = 3, k = 1), base undeflected.
    tip : array_like, shape (2,)
        Tip position [m], inertial frame.
    samples : int
        Points per elbow branch of each loop.

    Returns
    -------
    list of ndarray, shape (M, 3)
        One closed loop per connected component (0, 1 or 2 loops), joint
        angles [rad]; consecutive rows are neighbours and the last row
        neighbours the first.
    """
    require_planar(robot, "the self-motion manifold", n=3)
    lengths = robot.planar.link_lengths
    tip = np.asarray(tip, dtype=float)
    inner, outer = robot.reach()
    if not inner + 1e-9 < np.hypot(tip[0], tip[1]) < outer - 1e-9:  # the boundary (round-off included) is outside
        return []
    loops = []
    for lo, hi in phi_intervals(lengths, tip):
        if hi - lo >= 2 * np.pi - 1e-12:  # elbow branches never meet: two loops
            phi = np.linspace(lo, hi, samples, endpoint=False)
            loops += [arm_ik(lengths, tip, phi, 1.0), arm_ik(lengths, tip, phi, -1.0)]
        else:
            # denser towards the ends, where the joints move fastest per unit phi (q2 ~ sqrt(phi - lo))
            phi = 0.5 * (lo + hi) + 0.5 * (hi - lo) * np.sin(np.linspace(-np.pi / 2, np.pi / 2, samples))
            loops.append(np.vstack([arm_ik(lengths, tip, phi, 1.0), arm_ik(lengths, tip, phi[-2:0:-1], -1.0)]))
    return loops


def nearest_configuration(robot: Robot, tip, q_ref, samples: int = 1441) -> np.ndarray:
    """The configuration on ``tip``'s self-motion manifold nearest ``q_ref`` (wrapped joint-angle distance).

    Parameters
    ----------
    robot : Robot
        A planar 3R arm (n = 3, k = 1).
    tip : array_like, shape (2,)
        Tip position [m].
    q_ref : array_like, shape (3,)
        Reference configuration [rad], e.g. the paper's (0, 0.5, 0.5).

    Returns
    -------
    ndarray, shape (3,)
        Joint angles [rad], each within pi of ``q_ref``.

    Raises
    ------
    FlexbaseError
        If ``tip`` is outside the workspace.
    """
    require_planar(robot, "the start-configuration rule", n=3)
    lengths = robot.planar.link_lengths
    tip = np.asarray(tip, dtype=float)
    q_ref = np.asarray(q_ref, dtype=float)

    def distance_sq(phi, elbow):
        return float(np.sum(wrap(arm_ik(lengths, tip, [phi], elbow)[0] - q_ref) ** 2))

    best = None
    for lo, hi in phi_intervals(lengths, tip):
        phi = np.linspace(lo, hi, samples)
        step = phi[1] - phi[0]
        for elbow in (1.0, -1.0):
            d = np.linalg.norm(wrap(arm_ik(lengths, tip, phi, elbow) - q_ref), axis=1)
            i = int(np.argmin(d))
            res = minimize_scalar(distance_sq, bounds=(max(lo, phi[i] - step), min(hi, phi[i] + step)), args=(elbow,),
                                  method="bounded", options={"xatol": 1e-12})
            if best is None or res.fun < best[0]:
                best = (res.fun, res.x, elbow)
    if best is None:
        raise FlexbaseError(
            f"start: tip position {np.round(tip, 4).tolist()} m is outside the workspace of {robot.name}"
        )
    return q_ref + wrap(arm_ik(lengths, tip, [best[1]], best[2])[0] - q_ref)
