"""Compiled rigid-body dynamics of any kinematic tree of 1-DoF joints: the fast path for URDF robots.

The tree is read once from a Pinocchio model (:func:`chain_params`), which
stays the reference of record: ``tests/dynamics/test_chain.py`` holds every term here
equal to :func:`flexbase.dynamics.pinocchio.pinocchio_terms` and
:func:`~flexbase.dynamics.pinocchio.pinocchio_forward` to 1e-10.

Every vector is in world axes (like Pinocchio's ``LOCAL_WORLD_ALIGNED``)
and every body quantity is taken about its own joint's origin ``p_i``: the
twist ``(v, w)`` is the velocity of the body point at ``p_i`` and the body's
angular velocity, accelerations are classical, a force ``(f, n)`` has its
moment about ``p_i``, and an inertia is ``(m, h = m (c - p_i), I_p)`` about
``p_i``.  Lever arms stay link-sized, so nothing cancels between large
terms (about the world origin the wrist's inertia would lose three digits
to the arm's m |c|^2).  One pass forward gives the joint frames, axes,
twists, accelerations at zero joint acceleration and each body's
Newton-Euler force (gravity included); one pass backward gives the bias
forces (recursive Newton-Euler) and the mass matrix (composite rigid
bodies).  The forward dynamics solve ``M a = f - nle`` by Cholesky.

Joints are numbered 0 .. nv-1 (Pinocchio's joint j is j-1 here) and joint i
moves coordinate i.  State layout: ``x = [xi (k), q (n), vb (k), dq (n)]``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._jit import jit
from ..errors import FlexbaseError
from ..structs import Terms
from .linalg import cholesky_solve_inplace, log3, mm
from .planar import net_force

REVOLUTE, PRISMATIC = 0, 1
#: Pinocchio joint models read here: (kind, unit axis, or None for an unaligned joint's own axis).
_JOINTS = {
    "JointModelRX": (REVOLUTE, (1.0, 0.0, 0.0)), "JointModelRY": (REVOLUTE, (0.0, 1.0, 0.0)),
    "JointModelRZ": (REVOLUTE, (0.0, 0.0, 1.0)), "JointModelRevoluteUnaligned": (REVOLUTE, None),
    "JointModelPX": (PRISMATIC, (1.0, 0.0, 0.0)), "JointModelPY": (PRISMATIC, (0.0, 1.0, 0.0)),
    "JointModelPZ": (PRISMATIC, (0.0, 0.0, 1.0)), "JointModelPrismaticUnaligned": (PRISMATIC, None),
}


class ChainWork(NamedTuple):
    """Scratch arrays that every call overwrites (like Pinocchio's Data); world axes, about each joint's origin.

    Attributes
    ----------
    R : ndarray, shape (nv, 3, 3)
        Joint frame orientations.
    p : ndarray, shape (nv, 3)
        Joint frame origins p_i [m].
    r : ndarray, shape (nv, 3)
        p_i minus the parent's origin (the world's: 0) [m].
    u : ndarray, shape (nv, 3)
        Joint axes.
    v : ndarray, shape (nv, 6)
        Body twists: velocity of the point at p_i, angular velocity [m/s, rad/s].
    a : ndarray, shape (nv, 6)
        Their classical accelerations at zero joint acceleration, without gravity [m/s^2, rad/s^2].
    ac : ndarray, shape (nv, 3)
        Body centre-of-mass accelerations, the same way [m/s^2].
    f : ndarray, shape (nv, 6)
        Body Newton-Euler forces with gravity, moment about p_i, then summed over each subtree [N, N m].
    cm : ndarray, shape (nv,)
        Body, then subtree (composite) masses [kg].
    ch : ndarray, shape (nv, 3)
        Body, then subtree first moments m (c - p_i) [kg m].
    cI : ndarray, shape (nv, 3, 3)
        Body, then subtree rotational inertias about p_i [kg m^2].
    M : ndarray, shape (nv, nv)
        Mass matrix, then its Cholesky factor (forward dynamics).
    nle : ndarray, shape (nv,)
        Bias forces (forward dynamics) [N, N m].
    """

    R: np.ndarray
    p: np.ndarray
    r: np.ndarray
    u: np.ndarray
    v: np.ndarray
    a: np.ndarray
    ac: np.ndarray
    f: np.ndarray
    cm: np.ndarray
    ch: np.ndarray
    cI: np.ndarray
    M: np.ndarray
    nle: np.ndarray


class ChainParams(NamedTuple):
    """The tree that the compiled functions take, built by :func:`chain_params`.

    Attributes
    ----------
    parent : ndarray of int64, shape (nv,)
        Parent joint of each joint (-1: the world).
    kind : ndarray of int64, shape (nv,)
        ``REVOLUTE`` (0) or ``PRISMATIC`` (1).
    axis : ndarray, shape (nv, 3)
        Unit joint axis in the joint frame.
    place_R, place_p : ndarray, shape (nv, 3, 3) and (nv, 3)
        Joint frame in its parent's frame at zero joint coordinate [-, m].
    mass : ndarray, shape (nv,)
        Mass of the body each joint moves (fixed links merged) [kg].
    com : ndarray, shape (nv, 3)
        Its centre of mass in the joint frame [m].
    inertia : ndarray, shape (nv, 3, 3)
        Its rotational inertia about the centre of mass, joint frame [kg m^2].
    gravity : ndarray, shape (3,)
        [m/s^2].
    tip_joint : int
        Joint that carries the tip frame.
    tip_R, tip_p : ndarray, shape (3, 3) and (3,)
        Tip frame in that joint's frame [-, m].
    com_src : ndarray of int64, shape (nv,)
        Which subtree's composite inertia gives joint i's column of the arm
        CoM Jacobian: i inside the arm's subtree, the first arm joint for its
        ancestors, -1 elsewhere.
    arm_root : int
        First arm joint (the arm is its subtree).
    K_b, D_b : ndarray, shape (k, k)
        Base stiffness and damping [N/m or N m/rad, N s/m or N m s/rad].
    D_m : ndarray, shape (n,)
        Arm joint damping [N m s/rad].
    m : int
        Task dimension (2, 3 or 6).
    R0 : ndarray, shape (3, 3)
        Orientation the pose task's rotation vector is measured from: the
        Pinocchio model's own ``R0`` array, shared, so that
        :func:`flexbase.dynamics.pinocchio.set_orientation_origin` sets it for both.
    load : ndarray, shape (k + 3,)
        External forces :func:`chain_forward` applies: a generalized force on the k base coordinates [N or
        N m], then a force at the tip point, world frame [N] (the Pinocchio model's own ``load`` array, shared:
        :func:`flexbase.dynamics.loads.apply` sets it for both).
    work : ChainWork
    """

    parent: np.ndarray
    kind: np.ndarray
    axis: np.ndarray
    place_R: np.ndarray
    place_p: np.ndarray
    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    gravity: np.ndarray
    tip_joint: int
    tip_R: np.ndarray
    tip_p: np.ndarray
    com_src: np.ndarray
    arm_root: int
    K_b: np.ndarray
    D_b: np.ndarray
    D_m: np.ndarray
    m: int
    R0: np.ndarray
    load: np.ndarray
    work: ChainWork


@jit
def chain_work(nv):
    """Fresh scratch arrays for a tree of ``nv`` joints."""
    return ChainWork(np.zeros((nv, 3, 3)), np.zeros((nv, 3)), np.zeros((nv, 3)), np.zeros((nv, 3)),
                     np.zeros((nv, 6)), np.zeros((nv, 6)), np.zeros((nv, 3)), np.zeros((nv, 6)), np.zeros(nv),
                     np.zeros((nv, 3)), np.zeros((nv, 3, 3)), np.zeros((nv, nv)), np.zeros(nv))


@jit
def chain_with_work(fields):
    """:class:`ChainParams` from its fields but the last, with fresh scratch arrays (``work``)."""
    return ChainParams(*fields, chain_work(fields[0].shape[0]))


def chain_params(pm) -> ChainParams:
    """The compiled functions' parameters, read from a built :class:`~flexbase.dynamics.pinocchio.PinocchioModel`.

    Raises
    ------
    FlexbaseError
        For a joint other than a revolute or prismatic one about a fixed axis,
        or a non-zero joint armature.
    """
    model = pm.model
    nv = model.nv
    parent = np.empty(nv, dtype=np.int64)
    kind = np.empty(nv, dtype=np.int64)
    axis = np.empty((nv, 3))
    for j in range(1, model.njoints):
        joint = model.joints[j]
        name = joint.shortname()
        if name not in _JOINTS or joint.idx_v != j - 1 or joint.idx_q != j - 1:
            raise FlexbaseError(f"urdf: joint {model.names[j]!r} is a Pinocchio {name}; the compiled chain allowed: "
                                f"{', '.join(_JOINTS)}")
        kind[j - 1], fixed = _JOINTS[name]
        axis[j - 1] = joint.extract().axis if fixed is None else fixed
        parent[j - 1] = model.parents[j] - 1
    if np.any(np.asarray(model.armature) != 0):
        raise FlexbaseError("urdf: joint armature must be zero for the compiled chain; allowed: 0")
    arm = pm.arm_root - 1
    com_src = np.full(nv, -1, dtype=np.int64)
    for i in range(nv):  # parents come before their children
        if i == arm or (parent[i] >= 0 and com_src[parent[i]] == parent[i]):
            com_src[i] = i
    j = arm
    while parent[j] >= 0:
        j = parent[j]
        com_src[j] = arm
    joints = range(1, model.njoints)
    frame = model.frames[pm.tip_id]
    work = chain_work(nv)
    return ChainParams(
        parent=parent, kind=kind, axis=axis,
        place_R=np.array([model.jointPlacements[j].rotation for j in joints]).reshape(nv, 3, 3),
        place_p=np.array([model.jointPlacements[j].translation for j in joints]).reshape(nv, 3),
        mass=np.array([model.inertias[j].mass for j in joints]),
        com=np.array([model.inertias[j].lever for j in joints]).reshape(nv, 3),
        inertia=np.array([model.inertias[j].inertia for j in joints]).reshape(nv, 3, 3),
        gravity=np.array(model.gravity.linear, dtype=float),
        tip_joint=int(frame.parentJoint) - 1, tip_R=np.array(frame.placement.rotation, order="C"),
        tip_p=np.array(frame.placement.translation), com_src=com_src, arm_root=arm,
        K_b=np.ascontiguousarray(pm.K_b, dtype=float), D_b=np.ascontiguousarray(pm.D_b, dtype=float),
        D_m=np.array(pm.D_m, dtype=float), m=int(pm.m), R0=pm.R0, load=pm.load, work=work,
    )


@jit
def _cross(ax, ay, az, bx, by, bz):
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@jit(inline="always")
def _kinematics(x, p):
    """Forward pass into ``p.work``: frames, axes, twists, accelerations and each body's inertia and force.

    Written with scalar indices only: an array view per body would cost a
    reference count each, more than the arithmetic here.
    """
    w = p.work
    Rw, pw, rw, uw, vw, aw, acw, fw, cm, ch, cI = w.R, w.p, w.r, w.u, w.v, w.a, w.ac, w.f, w.cm, w.ch, w.cI
    parent, kind, axis, PR, pp = p.parent, p.kind, p.axis, p.place_R, p.place_p
    mass, com, inertia = p.mass, p.com, p.inertia
    nv = x.shape[0] // 2
    gx, gy, gz = p.gravity[0], p.gravity[1], p.gravity[2]
    for i in range(nv):
        q = x[i]
        qd = x[nv + i]
        par = parent[i]
        if par < 0:
            for c in range(3):
                rw[i, c] = pp[i, c]
                pw[i, c] = 0.0
                for e in range(3):
                    Rw[i, c, e] = PR[i, c, e]  # A: the parent's orientation times the placement's
            vx, vy, vz, ox, oy, oz = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
            ax, ay, az, bx, by, bz = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        else:
            for c in range(3):
                rw[i, c] = Rw[par, c, 0] * pp[i, 0] + Rw[par, c, 1] * pp[i, 1] + Rw[par, c, 2] * pp[i, 2]
                pw[i, c] = pw[par, c]
                for e in range(3):
                    Rw[i, c, e] = (
                        Rw[par, c, 0] * PR[i, 0, e] + Rw[par, c, 1] * PR[i, 1, e] + Rw[par, c, 2] * PR[i, 2, e]
                    )
            vx, vy, vz, ox, oy, oz = vw[par, 0], vw[par, 1], vw[par, 2], vw[par, 3], vw[par, 4], vw[par, 5]
            ax, ay, az, bx, by, bz = aw[par, 0], aw[par, 1], aw[par, 2], aw[par, 3], aw[par, 4], aw[par, 5]
        lx, ly, lz = axis[i, 0], axis[i, 1], axis[i, 2]
        ux = Rw[i, 0, 0] * lx + Rw[i, 0, 1] * ly + Rw[i, 0, 2] * lz  # the axis in world axes
        uy = Rw[i, 1, 0] * lx + Rw[i, 1, 1] * ly + Rw[i, 1, 2] * lz
        uz = Rw[i, 2, 0] * lx + Rw[i, 2, 1] * ly + Rw[i, 2, 2] * lz
        uw[i, 0], uw[i, 1], uw[i, 2] = ux, uy, uz
        tx, ty, tz = ux * qd, uy * qd, uz * qd  # the joint's rate along its axis
        if kind[i] == REVOLUTE:
            # R = A exp([l]x q) = A (cos I + sin [l]x + (1 - cos) l l^T), row by row in place
            cq = np.cos(q)
            sq = np.sin(q)
            for c in range(3):
                a0, a1, a2 = Rw[i, c, 0], Rw[i, c, 1], Rw[i, c, 2]
                al = (1.0 - cq) * (a0 * lx + a1 * ly + a2 * lz)
                Rw[i, c, 0] = cq * a0 + sq * (a1 * lz - a2 * ly) + al * lx
                Rw[i, c, 1] = cq * a1 + sq * (a2 * lx - a0 * lz) + al * ly
                Rw[i, c, 2] = cq * a2 + sq * (a0 * ly - a1 * lx) + al * lz
        else:
            rw[i, 0] += ux * q
            rw[i, 1] += uy * q
            rw[i, 2] += uz * q
        rx, ry, rz = rw[i, 0], rw[i, 1], rw[i, 2]
        pw[i, 0] += rx
        pw[i, 1] += ry
        pw[i, 2] += rz
        # the parent's body point at p_i: v + w x r, a + alpha x r + w x (w x r)
        e0, e1, e2 = _cross(ox, oy, oz, rx, ry, rz)
        k0, k1, k2 = _cross(ox, oy, oz, e0, e1, e2)
        s0, s1, s2 = _cross(bx, by, bz, rx, ry, rz)
        vx, vy, vz = vx + e0, vy + e1, vz + e2
        ax, ay, az = ax + s0 + k0, ay + s1 + k1, az + s2 + k2
        e0, e1, e2 = _cross(ox, oy, oz, tx, ty, tz)  # w_parent x (u qd)
        if kind[i] == REVOLUTE:
            ox, oy, oz = ox + tx, oy + ty, oz + tz
            bx, by, bz = bx + e0, by + e1, bz + e2
        else:
            vx, vy, vz = vx + tx, vy + ty, vz + tz
            ax, ay, az = ax + 2.0 * e0, ay + 2.0 * e1, az + 2.0 * e2
        vw[i, 0], vw[i, 1], vw[i, 2], vw[i, 3], vw[i, 4], vw[i, 5] = vx, vy, vz, ox, oy, oz
        aw[i, 0], aw[i, 1], aw[i, 2], aw[i, 3], aw[i, 4], aw[i, 5] = ax, ay, az, bx, by, bz
        # the body: d = c - p_i = R com, I_c in world axes = R I_c R^T
        mi = mass[i]
        l0, l1, l2 = com[i, 0], com[i, 1], com[i, 2]
        dx = Rw[i, 0, 0] * l0 + Rw[i, 0, 1] * l1 + Rw[i, 0, 2] * l2
        dy = Rw[i, 1, 0] * l0 + Rw[i, 1, 1] * l1 + Rw[i, 1, 2] * l2
        dz = Rw[i, 2, 0] * l0 + Rw[i, 2, 1] * l1 + Rw[i, 2, 2] * l2
        for c in range(3):
            b0 = Rw[i, c, 0] * inertia[i, 0, 0] + Rw[i, c, 1] * inertia[i, 1, 0] + Rw[i, c, 2] * inertia[i, 2, 0]
            b1 = Rw[i, c, 0] * inertia[i, 0, 1] + Rw[i, c, 1] * inertia[i, 1, 1] + Rw[i, c, 2] * inertia[i, 2, 1]
            b2 = Rw[i, c, 0] * inertia[i, 0, 2] + Rw[i, c, 1] * inertia[i, 1, 2] + Rw[i, c, 2] * inertia[i, 2, 2]
            for e in range(c, 3):
                cI[i, c, e] = b0 * Rw[i, e, 0] + b1 * Rw[i, e, 1] + b2 * Rw[i, e, 2]
        I00, I11, I22, I01, I02, I12 = cI[i, 0, 0], cI[i, 1, 1], cI[i, 2, 2], cI[i, 0, 1], cI[i, 0, 2], cI[i, 1, 2]
        # Newton-Euler about the centre of mass: f = m (a_c - g), n_c = I alpha + w x (I w); moment about p_i
        e0, e1, e2 = _cross(ox, oy, oz, dx, dy, dz)
        k0, k1, k2 = _cross(ox, oy, oz, e0, e1, e2)
        s0, s1, s2 = _cross(bx, by, bz, dx, dy, dz)
        cx, cy, cz = ax + s0 + k0, ay + s1 + k1, az + s2 + k2
        acw[i, 0], acw[i, 1], acw[i, 2] = cx, cy, cz
        f0, f1, f2 = mi * (cx - gx), mi * (cy - gy), mi * (cz - gz)
        j0 = I00 * ox + I01 * oy + I02 * oz
        j1 = I01 * ox + I11 * oy + I12 * oz
        j2 = I02 * ox + I12 * oy + I22 * oz
        e0, e1, e2 = _cross(ox, oy, oz, j0, j1, j2)
        k0, k1, k2 = _cross(dx, dy, dz, f0, f1, f2)
        fw[i, 0], fw[i, 1], fw[i, 2] = f0, f1, f2
        fw[i, 3] = I00 * bx + I01 * by + I02 * bz + e0 + k0
        fw[i, 4] = I01 * bx + I11 * by + I12 * bz + e1 + k1
        fw[i, 5] = I02 * bx + I12 * by + I22 * bz + e2 + k2
        # its inertia about p_i: h = m d, I_p = I_c + m (|d|^2 I - d d^T)
        cm[i] = mi
        ch[i, 0], ch[i, 1], ch[i, 2] = mi * dx, mi * dy, mi * dz
        dd = dx * dx + dy * dy + dz * dz
        I01 -= mi * dx * dy
        I02 -= mi * dx * dz
        I12 -= mi * dy * dz
        cI[i, 0, 0] = I00 + mi * (dd - dx * dx)
        cI[i, 1, 1] = I11 + mi * (dd - dy * dy)
        cI[i, 2, 2] = I22 + mi * (dd - dz * dz)
        cI[i, 0, 1], cI[i, 0, 2], cI[i, 1, 2] = I01, I02, I12
        cI[i, 1, 0], cI[i, 2, 0], cI[i, 2, 1] = I01, I02, I12


@jit(inline="always")
def _mass_bias(x, p, M, nle):
    """Both passes: the mass matrix into M (nv, nv) and the bias forces with gravity into nle (nv,)."""
    _kinematics(x, p)
    w = p.work
    pw, rw, uw, fw, cm, ch, cI = w.p, w.r, w.u, w.f, w.cm, w.ch, w.cI
    parent, kind = p.parent, p.kind
    nv = x.shape[0] // 2
    M[:, :] = 0.0  # entries between joints on different branches stay zero
    for i in range(nv - 1, -1, -1):
        ux, uy, uz = uw[i, 0], uw[i, 1], uw[i, 2]
        f0, f1, f2, n0, n1, n2 = fw[i, 0], fw[i, 1], fw[i, 2], fw[i, 3], fw[i, 4], fw[i, 5]
        mc = cm[i]
        hx, hy, hz = ch[i, 0], ch[i, 1], ch[i, 2]
        # the composite inertia (complete: children come after their parent) times the joint's motion
        if kind[i] == REVOLUTE:
            nle[i] = ux * n0 + uy * n1 + uz * n2
            g0, g1, g2 = _cross(ux, uy, uz, hx, hy, hz)  # (u x h, I_p u)
            m0 = cI[i, 0, 0] * ux + cI[i, 0, 1] * uy + cI[i, 0, 2] * uz
            m1 = cI[i, 1, 0] * ux + cI[i, 1, 1] * uy + cI[i, 1, 2] * uz
            m2 = cI[i, 2, 0] * ux + cI[i, 2, 1] * uy + cI[i, 2, 2] * uz
        else:
            nle[i] = ux * f0 + uy * f1 + uz * f2
            g0, g1, g2 = mc * ux, mc * uy, mc * uz  # (m u, h x u)
            m0, m1, m2 = _cross(hx, hy, hz, ux, uy, uz)
        j = i
        while j >= 0:  # joint j's component of that force, moment taken about p_j
            if kind[j] == REVOLUTE:
                e0, e1, e2 = _cross(pw[i, 0] - pw[j, 0], pw[i, 1] - pw[j, 1], pw[i, 2] - pw[j, 2], g0, g1, g2)
                val = uw[j, 0] * (m0 + e0) + uw[j, 1] * (m1 + e1) + uw[j, 2] * (m2 + e2)
            else:
                val = uw[j, 0] * g0 + uw[j, 1] * g1 + uw[j, 2] * g2
            M[i, j] = val
            M[j, i] = val
            j = parent[j]
        par = parent[i]
        if par >= 0:  # move the subtree's force and inertia to the parent's origin: r = p_i - p_par
            rx, ry, rz = rw[i, 0], rw[i, 1], rw[i, 2]
            e0, e1, e2 = _cross(rx, ry, rz, f0, f1, f2)
            fw[par, 0] += f0
            fw[par, 1] += f1
            fw[par, 2] += f2
            fw[par, 3] += n0 + e0
            fw[par, 4] += n1 + e1
            fw[par, 5] += n2 + e2
            # I_par = I_p + 2 (r.h) I - h r^T - r h^T + m (|r|^2 I - r r^T), h_par = h + m r
            rh = rx * hx + ry * hy + rz * hz
            rr = rx * rx + ry * ry + rz * rz
            cI[par, 0, 0] += cI[i, 0, 0] + 2.0 * (rh - rx * hx) + mc * (rr - rx * rx)
            cI[par, 1, 1] += cI[i, 1, 1] + 2.0 * (rh - ry * hy) + mc * (rr - ry * ry)
            cI[par, 2, 2] += cI[i, 2, 2] + 2.0 * (rh - rz * hz) + mc * (rr - rz * rz)
            s01 = cI[i, 0, 1] - hx * ry - rx * hy - mc * rx * ry
            s02 = cI[i, 0, 2] - hx * rz - rx * hz - mc * rx * rz
            s12 = cI[i, 1, 2] - hy * rz - ry * hz - mc * ry * rz
            cI[par, 0, 1] += s01
            cI[par, 1, 0] += s01
            cI[par, 0, 2] += s02
            cI[par, 2, 0] += s02
            cI[par, 1, 2] += s12
            cI[par, 2, 1] += s12
            ch[par, 0] += hx + mc * rx
            ch[par, 1] += hy + mc * ry
            ch[par, 2] += hz + mc * rz
            cm[par] += mc


@jit(inline="always")
def _external(p, nle):
    """Subtract the generalized force of ``p.load`` from the bias forces ``nle`` (nv,), after :func:`_kinematics`.

    The base part acts on the first k coordinates as it is; the tip force F (world frame) at the tip point
    p_t gives joint j on the tip's support u_j . ((p_t - p_j) x F) (revolute) or u_j . F (prismatic): J^T F.
    """
    f = p.load
    k = f.shape[0] - 3
    for c in range(k):
        nle[c] -= f[c]
    fx, fy, fz = f[k], f[k + 1], f[k + 2]
    if fx == 0.0 and fy == 0.0 and fz == 0.0:
        return
    w = p.work
    Rw, pw, uw, t, tp = w.R, w.p, w.u, p.tip_joint, p.tip_p
    px = pw[t, 0] + Rw[t, 0, 0] * tp[0] + Rw[t, 0, 1] * tp[1] + Rw[t, 0, 2] * tp[2]
    py = pw[t, 1] + Rw[t, 1, 0] * tp[0] + Rw[t, 1, 1] * tp[1] + Rw[t, 1, 2] * tp[2]
    pz = pw[t, 2] + Rw[t, 2, 0] * tp[0] + Rw[t, 2, 1] * tp[1] + Rw[t, 2, 2] * tp[2]
    j = t
    while j >= 0:
        if p.kind[j] == REVOLUTE:
            m0, m1, m2 = _cross(px - pw[j, 0], py - pw[j, 1], pz - pw[j, 2], fx, fy, fz)
            nle[j] -= uw[j, 0] * m0 + uw[j, 1] * m1 + uw[j, 2] * m2
        else:
            nle[j] -= uw[j, 0] * fx + uw[j, 1] * fy + uw[j, 2] * fz
        j = p.parent[j]


@jit(inline="always")
def chain_forward(x, tau, p, out):
    """Forward dynamics of eq. (1) with the external forces ``p.load``: accelerations ``[ab; ddq]`` (nv,)
    [m/s^2, rad/s^2].

    Parameters
    ----------
    x : ndarray, shape (2 nv,)
        State [m, rad, m/s, rad/s].
    tau : ndarray, shape (n,)
        Arm joint torques [N m].
    p : ChainParams
    out : ndarray, shape (nv,)
        Receives the accelerations; returned.  Nothing is allocated.
    """
    w = p.work
    _mass_bias(x, p, w.M, w.nle)
    _external(p, w.nle)
    net_force(x, tau, w.nle, p.K_b, p.D_b, p.D_m, out)
    cholesky_solve_inplace(w.M, out)
    return out


@jit
def _tip_rotation(p):
    """Tip orientation (3, 3), from the joint frames of the last :func:`_kinematics` (pose task)."""
    Rw, t, T = p.work.R, p.tip_joint, p.tip_R
    R = np.empty((3, 3))
    for c in range(3):
        for e in range(3):
            R[c, e] = Rw[t, c, 0] * T[0, e] + Rw[t, c, 1] * T[1, e] + Rw[t, c, 2] * T[2, e]
    return R


@jit
def chain_terms(x, p):
    """Every term the controllers and the logger need, at state ``x`` (2 nv,): a :class:`~flexbase.structs.Terms`.

    The same terms as :func:`flexbase.dynamics.pinocchio.pinocchio_terms`:
    M (nv, nv), nle (nv,) with gravity, the tip Jacobian Jt (m, nv)
    (world axes, at the tip; for the pose task its last three rows are
    angular), its drift Jtdv (m,), the tip (m,) (position [m]; for the pose
    task then the rotation vector log3(R R0^T) [rad]), the arm's centre of
    mass (3,) [m], its Jacobian Jc (3, nv) and drift Jcdv (3,) [m/s^2].
    Every array is freshly allocated.
    """
    w = p.work
    pw, uw, cm, ch = w.p, w.u, w.cm, w.ch
    parent, kind, com_src = p.parent, p.kind, p.com_src
    nv = x.shape[0] // 2
    m = p.m
    M = np.empty((nv, nv))
    nle = np.empty(nv)
    _mass_bias(x, p, M, nle)
    t = p.tip_joint
    Rw, tp = w.R, p.tip_p
    dx = Rw[t, 0, 0] * tp[0] + Rw[t, 0, 1] * tp[1] + Rw[t, 0, 2] * tp[2]  # the tip's offset from its joint
    dy = Rw[t, 1, 0] * tp[0] + Rw[t, 1, 1] * tp[1] + Rw[t, 1, 2] * tp[2]
    dz = Rw[t, 2, 0] * tp[0] + Rw[t, 2, 1] * tp[1] + Rw[t, 2, 2] * tp[2]
    px, py, pz = pw[t, 0] + dx, pw[t, 1] + dy, pw[t, 2] + dz
    Jt = np.zeros((m, nv))
    j = t
    while j >= 0:  # the tip's support: the velocity of the tip point, then the angular velocity
        ux, uy, uz = uw[j, 0], uw[j, 1], uw[j, 2]
        if kind[j] == REVOLUTE:
            col = _cross(ux, uy, uz, px - pw[j, 0], py - pw[j, 1], pz - pw[j, 2])
            if m == 6:
                Jt[3, j], Jt[4, j], Jt[5, j] = ux, uy, uz
        else:
            col = (ux, uy, uz)
        for c in range(min(m, 3)):
            Jt[c, j] = col[c]
        j = parent[j]
    # the tip point's classical acceleration: a + alpha x d + w x (w x d)
    V = w.v
    Ac = w.a
    e0, e1, e2 = _cross(V[t, 3], V[t, 4], V[t, 5], dx, dy, dz)
    k0, k1, k2 = _cross(V[t, 3], V[t, 4], V[t, 5], e0, e1, e2)
    s0, s1, s2 = _cross(Ac[t, 3], Ac[t, 4], Ac[t, 5], dx, dy, dz)
    drift = (Ac[t, 0] + s0 + k0, Ac[t, 1] + s1 + k1, Ac[t, 2] + s2 + k2)
    pos = (px, py, pz)
    Jtdv = np.empty(m)
    tip = np.empty(m)
    for c in range(min(m, 3)):
        Jtdv[c] = drift[c]
        tip[c] = pos[c]
    if m == 6:
        Jtdv[3], Jtdv[4], Jtdv[5] = Ac[t, 3], Ac[t, 4], Ac[t, 5]
        psi = log3(mm(_tip_rotation(p), p.R0.T))
        tip[3], tip[4], tip[5] = psi[0], psi[1], psi[2]
    # the arm's centre of mass; column j from the composite of the arm bodies it moves (com_src), about p_j
    root = p.arm_root
    total = cm[root]
    com = np.empty(3)
    for c in range(3):
        com[c] = pw[root, c] + ch[root, c] / total
    Jc = np.zeros((3, nv))
    for j in range(nv):
        src = com_src[j]
        if src >= 0:
            mc = cm[src]
            ux, uy, uz = uw[j, 0], uw[j, 1], uw[j, 2]
            if kind[j] == REVOLUTE:
                col = _cross(ux, uy, uz, ch[src, 0] + mc * (pw[src, 0] - pw[j, 0]),
                             ch[src, 1] + mc * (pw[src, 1] - pw[j, 1]), ch[src, 2] + mc * (pw[src, 2] - pw[j, 2]))
            else:
                col = (mc * ux, mc * uy, mc * uz)
            for c in range(3):
                Jc[c, j] = col[c] / total
    Jcdv = np.zeros(3)
    for i in range(nv):
        if com_src[i] == i:  # an arm body
            f = p.mass[i] / total
            for c in range(3):
                Jcdv[c] += f * w.ac[i, c]
    return Terms(M, nle, Jt, Jtdv, tip, com, Jc, Jcdv)
