"""The Pinocchio model of a URDF robot: built once per robot from the normalised URDF, and checked.

Every link moved by an arm joint needs a positive mass and a positive-definite
inertia (after fixed links are merged into it), the mass matrix must be
positive definite and not too ill-conditioned, and the arm must be able to
move the tip in every task direction (:func:`check_task_rank`).  urdfdom's own
error lines are not printed; its error is quoted in the one-line
:class:`~flexbase.errors.FlexbaseError`.
"""

from __future__ import annotations

import os
import sys
import tempfile
import weakref
from contextlib import contextmanager
from typing import NamedTuple

import numpy as np

from ..errors import FlexbaseError
from .model import TASKS, Robot
from .urdf_xml import path_joints, read_urdf, urdf_text

#: Smallest ratio of the smallest to the largest eigenvalue of the mass matrix at q = 0 (the shipped robots and the
#: arms of example-robot-data: above 6e-6).
_MIN_MASS_EIGENVALUE_RATIO = 1e-12
#: Random arm configurations at which the task rank is checked.
_RANK_SAMPLES = 8
#: Each robot's parsed model (robots are immutable; the key is the object, so a new robot parses again).
_MODELS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def urdf_model(robot: Robot):
    """Pinocchio model of a URDF robot: ``(pin.Model, tip frame index, arm root joint index)``.

    The URDF is parsed once per robot object; every call returns its own copy of the model.
    """
    import pinocchio as pin

    if robot not in _MODELS:
        _MODELS[robot] = _build(robot)
    model, tip, root = _MODELS[robot]
    return pin.Model(model), tip, root


def prismatic_mask(robot: Robot) -> np.ndarray:
    """Which base directions are translations, (k,) bool (planar chains: all)."""
    if robot.planar is not None:
        return np.ones(robot.k, dtype=bool)
    model = urdf_model(robot)[0]
    return np.array([joint_kind(model, j) == "prismatic" for j in range(1, robot.k + 1)])


def joint_kind(model, j: int) -> str:
    """``prismatic`` or ``revolute`` for Pinocchio joint ``j``."""
    return "prismatic" if model.joints[j].shortname().startswith("JointModelP") else "revolute"


def _build(robot: Robot):
    """Pinocchio model of a URDF robot after every check of the built model.

    Returns
    -------
    model : pinocchio.Model
        The k base joints first, then the n arm joints.
    tip : int
        Frame index of the tip.
    arm_root : int
        Joint index of the first arm joint.
    """
    import pinocchio as pin

    path = robot.urdf
    text = urdf_text(robot, with_mount=True)
    with _stderr_captured() as said:
        try:
            model = pin.buildModelFromXML(text)
        except (RuntimeError, ValueError, TypeError) as exc:  # what urdfdom said is read before the capture ends
            parser = next((line.strip() for line in said() if line.strip().startswith("Error:")), "")
            raise FlexbaseError(
                f"urdf: Pinocchio cannot read {path}: {(str(exc).strip().splitlines() or [type(exc).__name__])[0]}"
                + (f" (urdfdom: {parser[6:].strip()})" if parser else "")
            ) from None
    k = robot.k
    for j in range(k + 1, model.njoints):
        mass, principal = model.inertias[j].mass, np.linalg.eigvalsh(model.inertias[j].inertia)
        what = ("a negative mass" if mass < 0 else "zero or missing inertia" if not mass > 0
                else "a negative principal moment of inertia" if principal.min() < 0
                else "a singular inertia matrix (a zero principal moment)" if principal.min() == 0 else None)
        if what:
            raise FlexbaseError(
                f"urdf: the link moved by joint {model.names[j]!r} has {what} (mass {mass:g} kg, principal moments "
                f"{np.round(principal, 12).tolist()} kg m^2); every link moved by an arm joint needs mass > 0 and a "
                "positive-definite inertia"
            )
    eig = np.linalg.eigvalsh(pin.crba(model, model.createData(), np.zeros(model.nq)))
    if not eig[0] > _MIN_MASS_EIGENVALUE_RATIO * eig[-1]:
        mounted = robot.mount is not None
        raise FlexbaseError(
            f"{'mount, ' if mounted else ''}urdf: the mass matrix of {path.name}{' on its mount' if mounted else ''}"
            " at q = 0 is singular or too ill-conditioned to simulate "
            f"(eigenvalues {eig[0]:.3g} to {eig[-1]:.3g} kg or kg m^2): a base joint moves no mass, or the masses, "
            "inertias and distances span too many orders of magnitude; allowed: base joints that carry a body with "
            f"mass and inertia, and a smallest eigenvalue above {_MIN_MASS_EIGENVALUE_RATIO:g} of the largest"
        )
    named = [i for i, f in enumerate(model.frames) if f.name == robot.tip_frame]
    tip = min(named, key=lambda i: model.frames[i].type != pin.FrameType.BODY)  # the link if a joint shares its name
    return model, tip, k + 1


class JointLimits(NamedTuple):
    """The arm joints' own limits, as the unmodified URDF gives them (before
    :func:`~flexbase.robots.urdf_xml.urdf_text` widens them).

    Attributes
    ----------
    names : tuple of str
        The arm joints in order (planar chains: ``joint_1`` ..).
    position : ndarray, shape (n, 2)
        Lower and upper position limits [rad or m]; ``-inf, inf`` for a joint without finite ones: a
        ``continuous`` joint, a ``<limit>`` without ``lower < upper`` (URDF's default 0, 0), every joint of a
        planar chain.
    velocity : ndarray, shape (n,)
        Speed limits [rad/s or m/s]; inf where the URDF gives none or a value <= 0.
    effort : ndarray, shape (n,)
        Torque (force) limits [N m or N]; inf where the URDF gives none or a value <= 0.
    """

    names: tuple
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


def joint_limits(robot: Robot) -> JointLimits:
    """The arm joints' limits (:class:`JointLimits`), read by Pinocchio's URDF reader from the unmodified URDF.

    Pinocchio's model of the file as it is holds ``lowerPositionLimit``,
    ``upperPositionLimit``, ``velocityLimit`` and ``effortLimit``; a
    ``continuous`` joint is an unbounded one there (two coordinates, no position limits).
    """
    n = robot.n
    if robot.planar is not None:
        return JointLimits(tuple(f"joint_{j + 1}" for j in range(n)), np.full((n, 2), [-np.inf, np.inf]),
                           np.full(n, np.inf), np.full(n, np.inf))
    import pinocchio as pin

    with _stderr_captured():
        model = pin.buildModelFromUrdf(str(robot.urdf))
    root = read_urdf(robot.urdf)
    names = tuple(name for name in path_joints(root, robot.tip_frame, str(robot.urdf))
                  if name not in robot.base_joints)
    position = np.full((n, 2), [-np.inf, np.inf])
    velocity, effort = np.full(n, np.inf), np.full(n, np.inf)
    for j, name in enumerate(names):
        joint = model.joints[model.getJointId(name)]
        if joint.nq == 1:  # an unbounded (continuous) joint has two coordinates and no position limits
            lo, hi = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
            if lo < hi:
                position[j] = lo, hi
        for out, values in ((velocity, model.velocityLimit), (effort, model.effortLimit)):
            if values[joint.idx_v] > 0:
                out[j] = values[joint.idx_v]
    return JointLimits(names, position, velocity, effort)


@contextmanager
def _stderr_captured():
    """Send what C++ code (urdfdom) writes to file descriptor 2 into a temporary file; yields a function giving its
    lines."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield lambda: (sink.seek(0), sink.read().decode(errors="replace").splitlines())[1]
        finally:
            os.dup2(saved, 2)
            os.close(saved)


def check_task_rank(model, tip: int, k: int, task: str, seed: int = 0) -> None:
    """Raise if the arm cannot move the tip in all ``task`` directions at any of a few random configurations."""
    import pinocchio as pin

    m = TASKS[task]
    data = model.createData()
    rng = np.random.default_rng(seed)
    rank = 0
    for _ in range(_RANK_SAMPLES):
        q = np.concatenate([np.zeros(k), rng.uniform(-np.pi, np.pi, model.nq - k)])
        J = pin.computeFrameJacobian(model, data, q, tip, pin.LOCAL_WORLD_ALIGNED)[:m, k:]
        rank = max(rank, np.linalg.matrix_rank(J, tol=1e-9))
    if rank < m:
        raise FlexbaseError(
            f"task: {task} needs the tip to move in {m} directions, but the arm's joints move it in only {rank}; "
            f"allowed: a task of at most {rank} dimensions "
            f"({', '.join(t for t, d in TASKS.items() if d <= rank) or 'none'})"
        )
