"""The workspace reach of a robot's tip."""

from __future__ import annotations

import numpy as np

from .build import joint_kind, joint_limits, urdf_model
from .model import Robot
from .urdf_xml import urdf_text

#: Seeded arm configurations whose forward kinematics :func:`reach_of` samples, the seed, and how many of the
#: farthest are refined by a local maximisation.
REACH_SAMPLES = 1000
REACH_SEED = 0
REACH_REFINED = 2
#: Outer reach per robot kinematics (normalised URDF, tip, joint limits): computed once per process.
_REACHES: dict[tuple, float] = {}


def reach_of(robot: Robot) -> tuple[np.ndarray, float, float]:
    """Centre (3,) [m], inner and outer reach of the tip [m] around the first arm joint, base undeflected.

    Planar chains: the exact annulus around joint 1.  URDF robots: the
    first arm joint's position with the base at zero, inner reach 0 and
    outer reach the largest distance of the tip from it over the arm's
    joint ranges (:func:`~flexbase.robots.build.joint_limits`; ``-pi, pi`` where unlimited), from
    the forward kinematics of :data:`REACH_SAMPLES` seeded configurations,
    the :data:`REACH_REFINED` farthest refined by L-BFGS-B within the ranges,
    and never above the sum of the joint-to-joint offsets from the first arm
    joint to the tip (the triangle inequality's bound).  Infinite if an arm
    joint is prismatic.  A lower bound of the true reach (the refined
    maximum is local), close to it (a straight arm is found from many
    samples).
    """
    if robot.planar is not None:
        inner, outer = robot.reach()
        return np.zeros(3), inner, outer
    import pinocchio as pin

    model, tip, arm_root = urdf_model(robot)
    data = model.createData()
    pin.forwardKinematics(model, data, np.zeros(model.nq))
    centre = data.oMi[arm_root].translation.copy()
    if any(joint_kind(model, j) == "prismatic" for j in range(arm_root, model.njoints)):
        return centre, 0.0, float("inf")
    limits = joint_limits(robot).position
    key = (urdf_text(robot, with_mount=True), robot.tip_frame, limits.tobytes())
    if key not in _REACHES:
        _REACHES[key] = _sampled_reach(model, tip, robot.k, centre, limits)
    return centre, 0.0, _REACHES[key]


def _sampled_reach(model, tip: int, k: int, centre: np.ndarray, limits: np.ndarray) -> float:
    """The outer reach of :func:`reach_of` [m]: sampled and refined distance of the tip from ``centre``, arm joints
    within ``limits`` (n, 2), the base (the first ``k`` joints) at zero."""
    import pinocchio as pin
    from scipy.optimize import minimize

    data = model.createData()
    lo = np.where(np.isfinite(limits[:, 0]), limits[:, 0], -np.pi)
    hi = np.where(np.isfinite(limits[:, 1]), limits[:, 1], np.pi)

    def negative_square(q):
        """-|tip - centre|^2 [m^2] and its gradient (n,) at arm joints ``q``."""
        J = pin.computeFrameJacobian(model, data, np.concatenate([np.zeros(k), q]), tip, pin.LOCAL_WORLD_ALIGNED)
        e = data.oMf[tip].translation - centre
        return -float(e @ e), -2.0 * J[:3, k:].T @ e

    samples = np.random.default_rng(REACH_SEED).uniform(lo, hi, (REACH_SAMPLES, len(lo)))
    squares = np.array([-negative_square(q)[0] for q in samples])
    for q in samples[np.argsort(squares)[-REACH_REFINED:]]:
        found = minimize(negative_square, q, jac=True, method="L-BFGS-B", bounds=list(zip(lo, hi)))
        squares = np.append(squares, -found.fun)
    offsets = [np.linalg.norm(model.jointPlacements[j].translation) for j in range(k + 2, model.njoints)]
    bound = float(sum(offsets) + np.linalg.norm(model.frames[tip].placement.translation))
    return min(float(np.sqrt(squares.max())), bound)
