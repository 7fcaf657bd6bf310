"""The partitioned terms of eq. (1), computed by Pinocchio.

For any robot (planar chain or URDF) a Pinocchio model is built with the k
base deflection joints first and the n arm joints after them, so that the
mass matrix partitions as ``[[H_b, H_bm], [H_bm^T, H_m]]`` and the bias
forces as ``[c_b; c_m]``.

State layout: ``x = [xi (k), q (n), vb (k), dq (n)]`` (every joint has one
coordinate; URDF continuous joints are read as revolute ones).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..errors import FlexbaseError
from ..robots.model import Robot
from ..structs import Terms
from .planar import net_force

#: Rotational inertia of the planar base body [kg m^2] per kg of base mass;
#: it never enters the planar motion (the base only translates), but both
#: rigid-body engines need a positive one.
BASE_GYRATION_SQ = 0.01
#: Inertia of a planar link about its own axis, as a share of its in-plane
#: inertia; off-plane, so it never enters the motion either.
LINK_AXIAL_SHARE = 0.01
#: Newton iterations of :func:`base_equilibrium` before it gives up.
EQUILIBRIUM_ITERATIONS = 50
#: Its stopping rule: |K_b xi + g_b| below this share of the gravity load |g| (plus 1 N).
EQUILIBRIUM_TOLERANCE = 1e-12


@dataclass
class PinocchioModel:
    """A Pinocchio model of a robot with what the dynamics functions need.

    Attributes
    ----------
    model, data : pinocchio.Model, pinocchio.Data
    tip_id : int
        Frame index of the tip.
    arm_root : int
        Joint index of the first arm joint (its subtree is the arm).
    k, n, m : int
        Base directions, arm joints, task dimension.
    K_b, D_b : ndarray, shape (k, k)
    D_m : ndarray, shape (n,)
    R0 : ndarray, shape (3, 3)
        Tip orientation the pose task's rotation vector is measured from
        (see :func:`set_orientation_origin`; identity until set).
    load : ndarray, shape (k + 3,)
        External forces that :func:`pinocchio_forward` applies (a plant's disturbances, zero for a
        controller's model): a generalized force on the k base coordinates [N or N m], then a force at the
        tip point, world frame [N] (:func:`flexbase.dynamics.loads.apply`; compiled models built from this
        one share the array).
    tip_body : pinocchio.Inertia or None
        The inertia of the body that carries the tip frame as built, payloads left out
        (:func:`flexbase.dynamics.loads.carry` adds them to it).
    """

    model: pin.Model
    data: pin.Data
    tip_id: int
    arm_root: int
    k: int
    n: int
    m: int
    K_b: np.ndarray
    D_b: np.ndarray
    D_m: np.ndarray
    R0: np.ndarray = field(default_factory=lambda: np.eye(3))
    load: np.ndarray | None = None
    tip_body: pin.Inertia | None = None

    def __post_init__(self):
        if self.load is None:
            self.load = np.zeros(self.k + 3)
        if self.tip_body is None:
            self.tip_body = pin.Inertia(self.model.inertias[self.model.frames[self.tip_id].parentJoint])


def planar_bodies(robot: Robot):
    """Spatial inertias of a planar chain's bodies, shared by the Pinocchio and MuJoCo builders.

    Returns
    -------
    list of (mass [kg], com (3,) [m], diagonal inertia about the com (3,) [kg m^2])
        The base body first, then the links.
    """
    c = robot.planar
    b = c.base_mass * BASE_GYRATION_SQ
    bodies = [(c.base_mass, np.zeros(3), np.array([b, b, b]))]
    for mass, com, inertia in zip(c.link_masses, c.link_com, c.link_inertia):
        bodies.append((mass, np.array([com, 0.0, 0.0]), np.array([LINK_AXIAL_SHARE * inertia, inertia, inertia])))
    return bodies


def _planar_model(robot: Robot) -> tuple[pin.Model, int, int]:
    chain = robot.planar
    model = pin.Model()
    parent = 0
    for j, axis in enumerate(chain.base_axes):
        joint = pin.JointModelPrismaticUnaligned(np.array([axis[0], axis[1], 0.0]))
        parent = model.addJoint(parent, joint, pin.SE3.Identity(), f"base_{j + 1}")
    bodies = planar_bodies(robot)
    mass, com, diag = bodies[0]
    model.appendBodyToJoint(parent, pin.Inertia(mass, com, np.diag(diag)), pin.SE3.Identity())
    placement = pin.SE3.Identity()
    arm_root = None
    for i, (mass, com, diag) in enumerate(bodies[1:]):
        parent = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint_{i + 1}")
        arm_root = arm_root or parent
        model.appendBodyToJoint(parent, pin.Inertia(mass, com, np.diag(diag)), pin.SE3.Identity())
        placement = pin.SE3(np.eye(3), np.array([chain.link_lengths[i], 0.0, 0.0]))
    tip = model.addFrame(pin.Frame(robot.tip_frame, parent, placement, pin.FrameType.OP_FRAME))
    return model, tip, arm_root


def build_pinocchio(robot: Robot) -> PinocchioModel:
    """Build the Pinocchio model of ``robot`` (planar chain or URDF)."""
    if robot.planar is not None:
        model, tip, arm_root = _planar_model(robot)
    else:
        from ..robots.build import urdf_model

        model, tip, arm_root = urdf_model(robot)
    model.gravity.linear = robot.gravity
    return PinocchioModel(
        model=model,
        data=model.createData(),
        tip_id=tip,
        arm_root=arm_root,
        k=robot.k,
        n=robot.n,
        m=robot.m,
        K_b=np.ascontiguousarray(robot.K_b),
        D_b=np.ascontiguousarray(robot.D_b),
        D_m=robot.D_m.copy(),
    )


def pinocchio_terms(x: np.ndarray, pm: PinocchioModel):
    """Every term the controllers and the logger need, at state ``x``, from Pinocchio.

    Parameters
    ----------
    x : ndarray, shape (2 nv,)
        State ``[xi, q, vb, dq]`` [m, rad, m/s, rad/s].
    pm : PinocchioModel

    Returns
    -------
    Terms
        :class:`flexbase.structs.Terms`.  For the ``pose`` task the last three rows of ``Jt`` and ``Jtdv`` are
        the tip's angular velocity and acceleration (world frame) and ``tip``
        holds the position [m] and the rotation vector psi = log3(R R0^T)
        [rad] of the tip orientation R relative to ``pm.R0`` (world frame).
    """
    model, data = pm.model, pm.data
    nv = model.nv
    q, v = x[:nv], x[nv:]
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    nle = pin.nonLinearEffects(model, data, q, v)
    pin.forwardKinematics(model, data, q, v, np.zeros(nv))
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    frame = pin.LOCAL_WORLD_ALIGNED
    J6 = pin.getFrameJacobian(model, data, pm.tip_id, frame)
    a6 = pin.getFrameClassicalAcceleration(model, data, pm.tip_id, frame)
    placement = data.oMf[pm.tip_id]
    if pm.m == 6:
        rows = slice(0, 6)
        drift = np.concatenate([a6.linear, a6.angular])
        tip = np.concatenate([placement.translation, pin.log3(placement.rotation @ pm.R0.T)])
    else:
        rows = slice(0, pm.m)
        drift = a6.linear[: pm.m]
        tip = placement.translation[: pm.m].copy()
    Jc = pin.jacobianSubtreeCenterOfMass(model, data, q, pm.arm_root)
    pin.centerOfMass(model, data, q, v, np.zeros(nv), True)
    # subtree centres of mass come in the subtree root joint's frame
    root = data.oMi[pm.arm_root]
    com = root.act(data.com[pm.arm_root])
    Jcdv = root.rotation @ data.acom[pm.arm_root]
    return Terms(M, nle, np.ascontiguousarray(J6[rows]), drift, tip, com, Jc, Jcdv)


def set_orientation_origin(pm: PinocchioModel, x: np.ndarray) -> None:
    """Measure the pose task's rotation vector from the tip orientation at state ``x`` (2 nv,): sets ``pm.R0``."""
    nv = pm.model.nv
    pin.framesForwardKinematics(pm.model, pm.data, x[:nv])
    pm.R0[:] = pm.data.oMf[pm.tip_id].rotation  # in place: compiled models built from pm share this array


def pinocchio_forward(x: np.ndarray, tau: np.ndarray, pm: PinocchioModel, out: np.ndarray | None = None) -> np.ndarray:
    """Forward dynamics of eq. (1) by Pinocchio's ABA, with the external forces ``pm.load``.

    Parameters
    ----------
    x : ndarray, shape (2 nv,)
        State [m, rad, m/s, rad/s].
    tau : ndarray, shape (n,)
        Arm joint torques [N m].
    pm : PinocchioModel
    out : ndarray, shape (nv,), optional
        Receives the accelerations ``[ab; ddq]`` [m/s^2, rad/s^2] (default: a new array); returned.
    """
    nv, k = pm.model.nv, pm.k
    f = np.zeros(nv)
    net_force(x, tau, f, pm.K_b, pm.D_b, pm.D_m, f)
    f[:k] += pm.load[:k]
    if np.any(pm.load[k:]):  # the tip force as a force on the tip's joint: its frame, moment about its origin
        frame = pm.model.frames[pm.tip_id]
        pin.framesForwardKinematics(pm.model, pm.data, x[:nv])
        local = pm.data.oMi[frame.parentJoint].rotation.T @ pm.load[k:]
        fext = pin.StdVec_Force()
        for j in range(pm.model.njoints):
            fext.append(pin.Force(local, np.cross(frame.placement.translation, local)) if j == frame.parentJoint
                        else pin.Force.Zero())
        acc = pin.aba(pm.model, pm.data, x[:nv], x[nv:], f, fext)
    else:
        acc = pin.aba(pm.model, pm.data, x[:nv], x[nv:], f)
    if out is None:
        return acc.copy()
    out[:] = acc
    return out


def base_equilibrium(pm: PinocchioModel, q0: np.ndarray, xi_start: np.ndarray | None = None) -> np.ndarray:
    """The static equilibrium of the base under gravity with the arm held at ``q0``.

    Solves ``K_b xi + g_b(xi, q0) = 0`` (g_b the base rows of the
    generalized gravity, Pinocchio's ``computeGeneralizedGravity``) by
    Newton's method with the exact Jacobian ``K_b + dg_b/dxi``
    (``computeGeneralizedGravityDerivatives``); nonlinear for rotation axes.

    Parameters
    ----------
    pm : PinocchioModel
    q0 : ndarray, shape (n,)
        Arm joint positions [rad or m].
    xi_start : ndarray, shape (k,), optional
        Newton's start [m or rad] (default: undeflected, zero).

    Returns
    -------
    ndarray, shape (k,)
        The deflection [m or rad]; zero without gravity.

    Raises
    ------
    FlexbaseError
        When Newton does not converge, or converges to an unstable
        equilibrium (``K_b + dg_b/dxi`` not positive definite: the mount cannot hold the arm).
    """
    model, data, k = pm.model, pm.data, pm.k
    xi = np.zeros(k) if xi_start is None else np.array(xi_start, dtype=float)
    for _ in range(EQUILIBRIUM_ITERATIONS):
        q = np.concatenate([xi, q0])
        g = pin.computeGeneralizedGravity(model, data, q)
        residual = pm.K_b @ xi + g[:k]
        stiffness = pm.K_b + pin.computeGeneralizedGravityDerivatives(model, data, q)[:k, :k]
        if not np.all(np.isfinite(residual)):
            break
        if np.linalg.norm(residual) <= EQUILIBRIUM_TOLERANCE * (1.0 + np.linalg.norm(g)):
            if np.any(np.linalg.eigvalsh((stiffness + stiffness.T) / 2) <= 0):
                raise FlexbaseError(
                    f"initial.xi: the base's static equilibrium under gravity, xi = {np.round(xi, 6).tolist()}, is "
                    "unstable "
                    "(the mount is too soft to hold the arm at initial.q); allowed: a stiffer mount, or initial.xi "
                    "given near a stable one"
                )
            return xi
        try:
            xi = xi - np.linalg.solve(stiffness, residual)
        except np.linalg.LinAlgError:  # a singular Jacobian: no Newton step
            break
    raise FlexbaseError(
        f"initial.xi: no static equilibrium of the base under gravity found in {EQUILIBRIUM_ITERATIONS} Newton steps "
        "from xi = " + ("0" if xi_start is None else str(np.asarray(xi_start).tolist()))
        + "; allowed: initial.xi given near the equilibrium (Newton's start), or a stiffer mount")
