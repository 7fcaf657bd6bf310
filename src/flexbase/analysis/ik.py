"""Start configurations by inverse kinematics for any robot: the tip at a point, within the joint limits, nearest
``q_ref``, with the base at its static equilibrium.

The tip position ``p(xi, q)`` [m] (the first 2 or 3 world coordinates of the
tip frame; the pose task's orientation is left free) is solved for ``q``
with the base deflection at its static equilibrium under gravity,
``xi = xi_eq(q)`` (:func:`flexbase.dynamics.pinocchio.base_equilibrium`, as a
scenario starts it; zero without gravity).  Its exact Jacobian is
``J_q + J_xi dxi_eq/dq`` with ``dxi_eq/dq = -(K_b + dg_b/dxi)^-1 dg_b/dq``
(Pinocchio's ``computeFrameJacobian`` and ``computeGeneralizedGravityDerivatives``).
Each step (closed-loop inverse kinematics) is

    dq = J# e + (I - J# J) (q_ref - q),   J# = J^T (J J^T + lambda^2 I)^-1,

a damped-least-squares move towards the point plus, in the (damped) null
space, the move towards ``q_ref``; converged, the second term vanishes: the
solution is a configuration on the point's self-motion manifold nearest
``q_ref`` (locally).  The step is limited to :data:`MAX_STEP` and the joints
are clipped to their URDF limits (:func:`flexbase.robots.urdf.joint_limits`;
joints without finite limits are free and end within pi of ``q_ref``).
The first attempt starts at ``q_ref``; if it does not converge,
:data:`RESTARTS` more start at seeded random configurations within the
limits and the converged one nearest ``q_ref`` is taken.  A point with no
converged attempt (or beyond :func:`flexbase.robots.urdf.reach_of`) is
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
from ..robots.model import Robot
from ..robots.urdf import _joint_kind, joint_limits, reach_of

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
        self.limits = joint_limits(robot)
        k, model = robot.k, self.pm.model
        self.revolute = np.array([_joint_kind(model, j) == "revolute" for j in range(k + 1, model.njoints)])
        self.gravity = bool(np.any(robot.gravity))
        self.centre, self.inner, self.outer = reach_of(robot)

    def tip(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Tip position (dim,) [m] and base deflection xi_eq(q) (k,) at arm configuration ``q`` (n,)."""
        xi = base_equilibrium(self.pm, np.asarray(q, dtype=float)) if self.gravity else np.zeros(self.robot.k)
        pin.framesForwardKinematics(self.pm.model, self.pm.data, np.concatenate([xi, q]))
        return self.pm.data.oMf[self.pm.tip_id].translation[: self.dim].copy(), xi

    def _nearest_turn(self, q, q_ref) -> np.ndarray:
        """``q`` with each revolute joint moved by whole turns to be nearest ``q_ref`` while within its limits."""
        shifted = q_ref + (q - q_ref + np.pi) % (2 * np.pi) - np.pi
        ok = self.revolute & (shifted >= self.limits[:, 0]) & (shifted <= self.limits[:, 1])
        return np.where(ok, shifted, q)

    def _attempt(self, point, q, q_ref) -> np.ndarray | None:
        """One CLIK run from ``q``: the converged configuration, or None."""
        model, data, k, d = self.pm.model, self.pm.data, self.robot.k, self.dim
        xi = np.zeros(k)
        lo, hi = self.limits[:, 0], self.limits[:, 1]
        q = np.clip(q, lo, hi)
        best, since = np.inf, 0
        for _ in range(ITERATIONS):
            if self.gravity:
                try:
                    xi = base_equilibrium(self.pm, q, xi)
                except FlexbaseError:  # no stable equilibrium here: the mount cannot hold the arm
                    return None
            x = np.concatenate([xi, q])
            J6 = pin.computeFrameJacobian(model, data, x, self.pm.tip_id, pin.LOCAL_WORLD_ALIGNED)
            e = point - data.oMf[self.pm.tip_id].translation[:d]
            error = float(np.linalg.norm(e))
            best, since = (error, 0) if error < 0.99 * best else (best, since + 1)
            if since > STALL:
                return None
            J = J6[:d, k:]
            if self.gravity:
                dg = pin.computeGeneralizedGravityDerivatives(model, data, x)
                J = J - J6[:d, :k] @ np.linalg.solve(self.pm.K_b + dg[:k, :k], dg[:k, k:])
            Jp = J.T @ np.linalg.inv(J @ J.T + min(error, DAMPING) ** 2 * np.eye(d))
            step = Jp @ e + (q_ref - q) - Jp @ (J @ (q_ref - q))
            if error < TOLERANCE and np.abs(step).max() < 1e-9:
                break
            step *= min(1.0, MAX_STEP / max(np.abs(step).max(), 1e-300))
            q_new = np.clip(q + step, lo, hi)
            if error < TOLERANCE and np.abs(q_new - q).max() < 1e-9:  # held at a limit
                break
            q = q_new
        if not np.all(np.isfinite(q)):
            return None
        try:
            tip, _ = self.tip(q)
        except FlexbaseError:
            return None
        return q if np.linalg.norm(tip - point) < TOLERANCE else None

    def solve(self, point, q_ref) -> np.ndarray | None:
        """The configuration (n,) [rad or m] with the tip at ``point`` (dim,) [m] nearest ``q_ref`` (n,), or None
        outside the workspace."""
        point = np.asarray(point, dtype=float)
        q_ref = np.asarray(q_ref, dtype=float)
        if np.linalg.norm(point - self.centre[: self.dim]) >= self.outer:
            return None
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
