"""Start configurations by inverse kinematics for any robot: the tip at a point, within the joint limits, nearest
``q_ref``, with the base at its static equilibrium.

The tip position ``p(xi, q)`` [m] (the first 2 or 3 world coordinates of the
tip frame; the pose task's orientation is left free) is solved for ``q``
with the base deflection at its static equilibrium under gravity,
``xi = xi_eq(q)`` (:func:`flexbase.dynamics.pinocchio.base_equilibrium`, as a
scenario starts it; zero without gravity).  Its exact Jacobian is
``J_q + J_xi dxi_eq/dq`` with ``dxi_eq/dq = -(K_b + dg_b/dxi)^-1 dg_b/dq``
(Pinocchio's ``computeFrameJacobian`` and ``computeGeneralizedGravityDerivatives``).
An attempt has two stages.  *Reach*: damped least squares (closed-loop
inverse kinematics), ``dq = J^T (J J^T + lambda^2 I)^-1 e`` with
``lambda = min(|e|, DAMPING)`` (exact near the solution), each step limited
to :data:`MAX_STEP` and the joints clipped to their URDF limits
(:func:`flexbase.robots.build.joint_limits`), until ``|e|`` <
:data:`TOLERANCE`.  *Slide*: steps along the self-motion manifold towards
``q_ref``, ``(I - J^+ J)(q_ref - q)``, each taken back onto the manifold by
the reach stage and halved until the distance to ``q_ref`` falls, until the
step vanishes: the projection of ``q - q_ref`` on the manifold's tangent is
then zero, the solution a configuration of the point's self-motion manifold
nearest ``q_ref`` (locally; revolute joints count by their nearest turn
within their limits, and joints without finite limits end within pi of
``q_ref``).
The first attempt starts at ``q_ref``; if it does not converge,
:data:`RESTARTS` more start at seeded random configurations within the
limits and the converged one nearest ``q_ref`` is taken.  A point with no
converged attempt (or outside the reach of :func:`flexbase.robots.reach.reach_of`) is
*outside the workspace*.

No maintained IK library fits better: ``pin-pink`` (Pinocchio) and ``mink``
(MuJoCo) solve one differential-IK QP per step (with ``qpsolvers`` and a QP
back end as new dependencies) and leave the convergence loop, the restarts,
the choice nearest ``q_ref`` and the base equilibrium to the caller, which
is this module.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..dynamics.pinocchio import base_equilibrium, build_pinocchio
from ..errors import FlexbaseError
from ..robots.build import joint_kind, joint_limits
from ..robots.model import Robot
from ..robots.reach import reach_of

#: Reached: the tip within this distance of the point [m].
TOLERANCE = 1e-9
#: Steps per attempt.
ITERATIONS = 300
#: Attempts from seeded random configurations after the one from q_ref fails.
RESTARTS = 4
#: Seed of the restarts' configurations (the same for every point: a point's answer does not depend on the others).
SEED = 0
#: Largest damping lambda of the least squares [m]; below it lambda = |e| (Levenberg-Marquardt: exact at convergence).
DAMPING = 0.05
#: The slide towards q_ref ends when its null-space step falls below this [rad or m].
NULL_STEP_END = 1e-9
#: An attempt gives up after this many steps without reducing |e| by 1 %.
STALL = 30
#: Largest joint step of one iteration (max norm) [rad or m].
MAX_STEP = 0.3
#: Joint range [rad] the restarts draw from for a joint without finite limits.
FREE_RANGE = (-np.pi, np.pi)


def sampling_ranges(limits: np.ndarray) -> np.ndarray:
    """(n, 2) ranges random configurations are drawn from [rad or m]: the joint limits (n, 2), or
    :data:`FREE_RANGE` for a joint without finite limits or with a range beyond a turn (every angle is in it)."""
    lo, hi = limits[:, 0], limits[:, 1]
    limited = np.isfinite(lo) & np.isfinite(hi) & (hi - lo < 2 * np.pi + 1e-9)
    return np.column_stack([np.where(limited, lo, FREE_RANGE[0]), np.where(limited, hi, FREE_RANGE[1])])


class TipIK:
    """The start-configuration rule ``nearest`` for one robot (module docstring).

    Parameters
    ----------
    robot : Robot
        Any robot; its tip position has ``dim`` = 2 (planar chains) or 3 coordinates.

    Attributes
    ----------
    dim : int
        Coordinates of a tip point.
    limits : ndarray, shape (n, 2)
        Arm joint limits [rad or m] (``-inf, inf`` when unlimited).
    """

    def __init__(self, robot: Robot):
        self.robot = robot
        self.pm = build_pinocchio(robot)
        self.dim = 2 if robot.planar is not None else 3
        self.limits = joint_limits(robot).position
        k, model = robot.k, self.pm.model
        self.revolute = np.array([joint_kind(model, j) == "revolute" for j in range(k + 1, model.njoints)])
        self.gravity = bool(np.any(robot.gravity))
        self.centre, self.inner, self.outer = reach_of(robot)

    def _nearest_turn(self, q, q_ref) -> np.ndarray:
        """``q`` with each revolute joint moved by whole turns to be nearest ``q_ref`` while within its limits."""
        shifted = q_ref + (q - q_ref + np.pi) % (2 * np.pi) - np.pi
        ok = self.revolute & (shifted >= self.limits[:, 0]) & (shifted <= self.limits[:, 1])
        return np.where(ok, shifted, q)

    def _residual(self, point, q, xi) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """Tip error e (dim,) [m], its exact Jacobian (dim, n) and xi_eq(q) (k,) (Newton from ``xi``); None where
        the base has no stable equilibrium."""
        model, data, k, d = self.pm.model, self.pm.data, self.robot.k, self.dim
        if self.gravity:
            try:
                xi = base_equilibrium(self.pm, q, xi)
            except FlexbaseError:  # the mount cannot hold the arm here
                return None
        x = np.concatenate([xi, q])
        J6 = pin.computeFrameJacobian(model, data, x, self.pm.tip_id, pin.LOCAL_WORLD_ALIGNED)
        e = point - data.oMf[self.pm.tip_id].translation[:d]
        J = J6[:d, k:]
        if self.gravity:
            dg = pin.computeGeneralizedGravityDerivatives(model, data, x)
            J = J - J6[:d, :k] @ np.linalg.solve(self.pm.K_b + dg[:k, :k], dg[:k, k:])
        return e, J, xi

    def _reach(self, point, q) -> np.ndarray | None:
        """Damped least squares from ``q`` (clipped to the limits) until the tip is within :data:`TOLERANCE` of
        ``point``: that configuration, or None (stalled, diverged or out of steps)."""
        lo, hi = self.limits[:, 0], self.limits[:, 1]
        q, xi = np.clip(q, lo, hi), np.zeros(self.robot.k)
        best, since = np.inf, 0
        for _ in range(ITERATIONS):
            res = self._residual(point, q, xi)
            if res is None:
                return None
            e, J, xi = res
            error = float(np.linalg.norm(e))
            if error < TOLERANCE:
                return q
            best, since = (error, 0) if error < 0.99 * best else (best, since + 1)
            if since > STALL or not np.isfinite(error):
                return None
            step = J.T @ np.linalg.solve(J @ J.T + min(error, DAMPING) ** 2 * np.eye(self.dim), e)
            q = np.clip(q + step * min(1.0, MAX_STEP / max(np.abs(step).max(), 1e-300)), lo, hi)
        return None

    def _offset(self, q, q_ref) -> np.ndarray:
        """q - q_ref (n,), revolute joints by the nearest turn within the limits (:meth:`_nearest_turn`)."""
        return self._nearest_turn(q, q_ref) - q_ref

    def _attempt(self, point, q, q_ref) -> np.ndarray | None:
        """One attempt from ``q``: reach the point (:meth:`_reach`), then slide along the self-motion manifold
        towards ``q_ref`` (null-space steps, each taken back onto the manifold by :meth:`_reach`, halved until
        the distance to ``q_ref`` falls); the configuration reached, or None."""
        q = self._reach(point, q)
        if q is None:
            return None
        distance = np.linalg.norm(self._offset(q, q_ref))
        for _ in range(ITERATIONS):
            res = self._residual(point, q, np.zeros(self.robot.k))
            if res is None:
                break
            J = res[1]
            move = -self._offset(q, q_ref)
            move -= np.linalg.pinv(J) @ (J @ move)
            size = np.abs(move).max()
            if size < NULL_STEP_END:
                break
            scale = min(1.0, MAX_STEP / size)
            while scale * size >= NULL_STEP_END:
                trial = self._reach(point, q + scale * move)
                if trial is not None and np.linalg.norm(self._offset(trial, q_ref)) < distance:
                    q, distance = trial, np.linalg.norm(self._offset(trial, q_ref))
                    break
                scale /= 2
            else:
                break
        return q

    def solve(self, point, q_ref) -> np.ndarray | None:
        """The configuration (n,) [rad or m] with the tip at ``point`` (dim,) [m] nearest ``q_ref`` (n,), or None
        outside the workspace."""
        point = np.asarray(point, dtype=float)
        q_ref = np.asarray(q_ref, dtype=float)
        distance = np.linalg.norm(point - self.centre[: self.dim])
        if distance >= self.outer or (self.inner > 0 and distance <= self.inner):  # beyond the reach, or within
            return None  # a planar chain's inner reach
        q = self._attempt(point, q_ref, q_ref)
        if q is not None:
            return self._nearest_turn(q, q_ref)
        ranges = sampling_ranges(self.limits)
        rng = np.random.default_rng(SEED)
        found = []
        for _ in range(RESTARTS):
            q = self._attempt(point, ranges[:, 0] + rng.random(self.robot.n) * (ranges[:, 1] - ranges[:, 0]), q_ref)
            if q is not None:
                found.append(self._nearest_turn(q, q_ref))
        return min(found, key=lambda s: float(np.linalg.norm(s - q_ref))) if found else None
