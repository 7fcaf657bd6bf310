"""Compiled rigid-body dynamics of any kinematic tree of 1-DoF joints: the fast path for URDF robots.

The tree is read once from a Pinocchio model (:func:`chain_params`), which
stays the reference of record: ``tests/test_chain.py`` holds every term here
equal to :func:`flexbase.dynamics.pinocchio.pinocchio_terms` and
:func:`~flexbase.dynamics.pinocchio.pinocchio_forward` to 1e-10.

Every quantity is expressed in the world frame at the world origin (as in
Pinocchio's world-frame CRBA), so the backward passes add children into
parents with no change of frame.  Spatial motion vectors are ``(v, w)``
(linear, then angular), forces ``(f, n)``; a body's spatial inertia about
the origin is ``(m, h = m c, I_O = I_c + m (|c|^2 I - c c^T))``, acting on
a motion as ``(m v - h x w, h x v + I_O w)``.  One pass forward gives the
joint frames, motion subspaces ``S_i``, velocities and velocity-product
accelerations; one pass backward gives the mass matrix (composite rigid
bodies) and the bias forces (recursive Newton-Euler with gravity as a base
acceleration).  The forward dynamics solve ``M a = f - nle`` by Cholesky:
at nv ~ 10 this costs no more than the articulated-body algorithm and
shares all of its code with the terms.

Joints are numbered 0 .. nv-1 (Pinocchio's joint j is j-1 here) and joint i
moves coordinate i.  State layout: ``x = [xi (k), q (n), vb (k), dq (n)]``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from ..errors import FlexbaseError
from ..structs import Terms
from .linalg import cholesky_solve_inplace, log3, mm
from .planar import passive_force

REVOLUTE, PRISMATIC = 0, 1
#: Pinocchio joint models read here: (kind, unit axis, or None for an unaligned joint's own axis).
_JOINTS = {
    "JointModelRX": (REVOLUTE, (1.0, 0.0, 0.0)), "JointModelRY": (REVOLUTE, (0.0, 1.0, 0.0)),
    "JointModelRZ": (REVOLUTE, (0.0, 0.0, 1.0)), "JointModelRevoluteUnaligned": (REVOLUTE, None),
    "JointModelPX": (PRISMATIC, (1.0, 0.0, 0.0)), "JointModelPY": (PRISMATIC, (0.0, 1.0, 0.0)),
    "JointModelPZ": (PRISMATIC, (0.0, 0.0, 1.0)), "JointModelPrismaticUnaligned": (PRISMATIC, None),
}


class ChainWork(NamedTuple):
    """Scratch arrays that every call overwrites (like Pinocchio's Data); world frame, at the origin.

    Attributes
    ----------
    R : ndarray, shape (nv, 3, 3)
        Joint frame orientations.
    p : ndarray, shape (nv, 3)
        Joint frame origins [m].
    S : ndarray, shape (nv, 6)
        Motion subspaces (joint i's column of the spatial Jacobian).
    v : ndarray, shape (nv, 6)
        Body spatial velocities [m/s, rad/s].
    a : ndarray, shape (nv, 6)
        Body spatial accelerations at zero joint acceleration, without gravity [m/s^2, rad/s^2].
    f : ndarray, shape (nv, 6)
        Body forces of Newton-Euler with gravity, then summed over each subtree [N, N m].
    c : ndarray, shape (nv, 3)
        Body centres of mass [m].
    cm : ndarray, shape (nv,)
        Body, then subtree (composite) masses [kg].
    ch : ndarray, shape (nv, 3)
        Body, then subtree first moments m c [kg m].
    cI : ndarray, shape (nv, 3, 3)
        Body, then subtree rotational inertias about the origin [kg m^2].
    M : ndarray, shape (nv, nv)
        Mass matrix, then its Cholesky factor (forward dynamics).
    nle : ndarray, shape (nv,)
        Bias forces (forward dynamics) [N, N m].
    """

    R: np.ndarray
    p: np.ndarray
    S: np.ndarray
    v: np.ndarray
    a: np.ndarray
    f: np.ndarray
    c: np.ndarray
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
        Orientation the pose task's rotation vector is measured from; mutable
        (see :func:`set_chain_orientation_origin`).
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
    work: ChainWork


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
    work = ChainWork(R=np.zeros((nv, 3, 3)), p=np.zeros((nv, 3)), S=np.zeros((nv, 6)), v=np.zeros((nv, 6)),
                     a=np.zeros((nv, 6)), f=np.zeros((nv, 6)), c=np.zeros((nv, 3)), cm=np.zeros(nv),
                     ch=np.zeros((nv, 3)), cI=np.zeros((nv, 3, 3)), M=np.zeros((nv, nv)), nle=np.zeros(nv))
    return ChainParams(
        parent=parent, kind=kind, axis=axis,
        place_R=np.array([model.jointPlacements[j].rotation for j in joints]).reshape(nv, 3, 3),
        place_p=np.array([model.jointPlacements[j].translation for j in joints]).reshape(nv, 3),
        mass=np.array([model.inertias[j].mass for j in joints]),
        com=np.array([model.inertias[j].lever for j in joints]).reshape(nv, 3),
        inertia=np.array([model.inertias[j].inertia for j in joints]).reshape(nv, 3, 3),
        gravity=np.array(model.gravity.linear, dtype=float),
        tip_joint=int(frame.parentJoint) - 1, tip_R=np.array(frame.placement.rotation),
        tip_p=np.array(frame.placement.translation), com_src=com_src, arm_root=arm,
        K_b=np.ascontiguousarray(pm.K_b, dtype=float), D_b=np.ascontiguousarray(pm.D_b, dtype=float),
        D_m=np.array(pm.D_m, dtype=float), m=int(pm.m), R0=np.array(pm.R0, dtype=float), work=work,
    )


@njit(cache=True)
def _cross(ax, ay, az, bx, by, bz):
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@njit(cache=True)
def _kinematics(x, p):
    """Forward pass: joint frames, S, v, a and the bodies' inertias and Newton-Euler forces into ``p.work``.

    Written with scalar indices only: an array view per body would cost a
    reference count each, more than the arithmetic here.
    """
    w = p.work
    Rw, pw, Sw, vw, aw, fw, cw, cm, ch, cI = w.R, w.p, w.S, w.v, w.a, w.f, w.c, w.cm, w.ch, w.cI
    parent, kind, axis, PR, pp = p.parent, p.kind, p.axis, p.place_R, p.place_p
    mass, com, inertia = p.mass, p.com, p.inertia
    nv = x.shape[0] // 2
    gx, gy, gz = p.gravity[0], p.gravity[1], p.gravity[2]
    A = np.empty((3, 3))  # parent orientation times the joint placement
    for i in range(nv):
        q = x[i]
        qd = x[nv + i]
        par = parent[i]
        if par < 0:
            for r in range(3):
                pw[i, r] = pp[i, r]
                for c in range(3):
                    A[r, c] = PR[i, r, c]
        else:
            for r in range(3):
                pw[i, r] = pw[par, r] + Rw[par, r, 0] * pp[i, 0] + Rw[par, r, 1] * pp[i, 1] + Rw[par, r, 2] * pp[i, 2]
                for c in range(3):
                    A[r, c] = Rw[par, r, 0] * PR[i, 0, c] + Rw[par, r, 1] * PR[i, 1, c] + Rw[par, r, 2] * PR[i, 2, c]
        ux, uy, uz = axis[i, 0], axis[i, 1], axis[i, 2]
        ax = A[0, 0] * ux + A[0, 1] * uy + A[0, 2] * uz  # world axis
        ay = A[1, 0] * ux + A[1, 1] * uy + A[1, 2] * uz
        az = A[2, 0] * ux + A[2, 1] * uy + A[2, 2] * uz
        if kind[i] == REVOLUTE:
            # R = A exp([u]x q) = A (cos I + sin [u]x + (1 - cos) u u^T)
            cq = np.cos(q)
            sq = np.sin(q)
            for r in range(3):
                a0, a1, a2 = A[r, 0], A[r, 1], A[r, 2]
                ar = (1.0 - cq) * (a0 * ux + a1 * uy + a2 * uz)
                Rw[i, r, 0] = cq * a0 + sq * (a1 * uz - a2 * uy) + ar * ux
                Rw[i, r, 1] = cq * a1 + sq * (a2 * ux - a0 * uz) + ar * uy
                Rw[i, r, 2] = cq * a2 + sq * (a0 * uy - a1 * ux) + ar * uz
            s0, s1, s2 = _cross(pw[i, 0], pw[i, 1], pw[i, 2], ax, ay, az)
            s3, s4, s5 = ax, ay, az
        else:
            for r in range(3):
                for c in range(3):
                    Rw[i, r, c] = A[r, c]
            pw[i, 0] += ax * q
            pw[i, 1] += ay * q
            pw[i, 2] += az * q
            s0, s1, s2 = ax, ay, az
            s3, s4, s5 = 0.0, 0.0, 0.0
        Sw[i, 0], Sw[i, 1], Sw[i, 2], Sw[i, 3], Sw[i, 4], Sw[i, 5] = s0, s1, s2, s3, s4, s5
        # velocity v = v_par + S qd, acceleration a = a_par + v_par x (S qd)
        sx, sy, sz, tx, ty, tz = s0 * qd, s1 * qd, s2 * qd, s3 * qd, s4 * qd, s5 * qd
        if par < 0:
            vx, vy, vz, ox, oy, oz = sx, sy, sz, tx, ty, tz
            for r in range(6):
                aw[i, r] = 0.0
        else:
            vx, vy, vz, ox, oy, oz = vw[par, 0], vw[par, 1], vw[par, 2], vw[par, 3], vw[par, 4], vw[par, 5]
            l0, l1, l2 = _cross(ox, oy, oz, sx, sy, sz)
            m0, m1, m2 = _cross(vx, vy, vz, tx, ty, tz)
            n0, n1, n2 = _cross(ox, oy, oz, tx, ty, tz)
            aw[i, 0] = aw[par, 0] + l0 + m0
            aw[i, 1] = aw[par, 1] + l1 + m1
            aw[i, 2] = aw[par, 2] + l2 + m2
            aw[i, 3] = aw[par, 3] + n0
            aw[i, 4] = aw[par, 4] + n1
            aw[i, 5] = aw[par, 5] + n2
            vx, vy, vz, ox, oy, oz = vx + sx, vy + sy, vz + sz, ox + tx, oy + ty, oz + tz
        vw[i, 0], vw[i, 1], vw[i, 2], vw[i, 3], vw[i, 4], vw[i, 5] = vx, vy, vz, ox, oy, oz
        # the body's inertia about the origin: c = p + R com, h = m c, I_O = R I_c R^T + m (|c|^2 I - c c^T)
        mi = mass[i]
        l0, l1, l2 = com[i, 0], com[i, 1], com[i, 2]
        cx = pw[i, 0] + Rw[i, 0, 0] * l0 + Rw[i, 0, 1] * l1 + Rw[i, 0, 2] * l2
        cy = pw[i, 1] + Rw[i, 1, 0] * l0 + Rw[i, 1, 1] * l1 + Rw[i, 1, 2] * l2
        cz = pw[i, 2] + Rw[i, 2, 0] * l0 + Rw[i, 2, 1] * l1 + Rw[i, 2, 2] * l2
        cw[i, 0], cw[i, 1], cw[i, 2] = cx, cy, cz
        hx, hy, hz = mi * cx, mi * cy, mi * cz
        cm[i] = mi
        ch[i, 0], ch[i, 1], ch[i, 2] = hx, hy, hz
        for r in range(3):
            b0 = Rw[i, r, 0] * inertia[i, 0, 0] + Rw[i, r, 1] * inertia[i, 1, 0] + Rw[i, r, 2] * inertia[i, 2, 0]
            b1 = Rw[i, r, 0] * inertia[i, 0, 1] + Rw[i, r, 1] * inertia[i, 1, 1] + Rw[i, r, 2] * inertia[i, 2, 1]
            b2 = Rw[i, r, 0] * inertia[i, 0, 2] + Rw[i, r, 1] * inertia[i, 1, 2] + Rw[i, r, 2] * inertia[i, 2, 2]
            for c in range(r, 3):
                cI[i, r, c] = b0 * Rw[i, c, 0] + b1 * Rw[i, c, 1] + b2 * Rw[i, c, 2]
        cc = cx * cx + cy * cy + cz * cz
        I00 = cI[i, 0, 0] + mi * (cc - cx * cx)
        I11 = cI[i, 1, 1] + mi * (cc - cy * cy)
        I22 = cI[i, 2, 2] + mi * (cc - cz * cz)
        I01 = cI[i, 0, 1] - mi * cx * cy
        I02 = cI[i, 0, 2] - mi * cx * cz
        I12 = cI[i, 1, 2] - mi * cy * cz
        cI[i, 0, 0], cI[i, 1, 1], cI[i, 2, 2] = I00, I11, I22
        cI[i, 0, 1], cI[i, 0, 2], cI[i, 1, 2] = I01, I02, I12
        cI[i, 1, 0], cI[i, 2, 0], cI[i, 2, 1] = I01, I02, I12
        # Newton-Euler: f = Y (a - g) + v x* (Y v), with Y m = (m v - h x w, h x v + I w)
        e0, e1, e2 = _cross(hx, hy, hz, ox, oy, oz)
        yv0, yv1, yv2 = mi * vx - e0, mi * vy - e1, mi * vz - e2
        e0, e1, e2 = _cross(hx, hy, hz, vx, vy, vz)
        yw0 = e0 + I00 * ox + I01 * oy + I02 * oz
        yw1 = e1 + I01 * ox + I11 * oy + I12 * oz
        yw2 = e2 + I02 * ox + I12 * oy + I22 * oz
        bx, by, bz = aw[i, 0] - gx, aw[i, 1] - gy, aw[i, 2] - gz
        ex, ey, ez = aw[i, 3], aw[i, 4], aw[i, 5]
        e0, e1, e2 = _cross(hx, hy, hz, ex, ey, ez)
        g0, g1, g2 = _cross(hx, hy, hz, bx, by, bz)
        k0, k1, k2 = _cross(ox, oy, oz, yv0, yv1, yv2)  # v x* (f, n) = (w x f, w x n + v x f)
        r0, r1, r2 = _cross(ox, oy, oz, yw0, yw1, yw2)
        t0, t1, t2 = _cross(vx, vy, vz, yv0, yv1, yv2)
        fw[i, 0] = mi * bx - e0 + k0
        fw[i, 1] = mi * by - e1 + k1
        fw[i, 2] = mi * bz - e2 + k2
        fw[i, 3] = g0 + I00 * ex + I01 * ey + I02 * ez + r0 + t0
        fw[i, 4] = g1 + I01 * ex + I11 * ey + I12 * ez + r1 + t1
        fw[i, 5] = g2 + I02 * ex + I12 * ey + I22 * ez + r2 + t2


@njit(cache=True)
def _mass_bias(x, p, M, nle):
    """Both passes: the mass matrix into M (nv, nv) and the bias forces with gravity into nle (nv,)."""
    _kinematics(x, p)
    w = p.work
    Sw, fw, cm, ch, cI = w.S, w.f, w.cm, w.ch, w.cI
    parent = p.parent
    nv = x.shape[0] // 2
    M[:, :] = 0.0  # entries between joints on different branches stay zero
    for i in range(nv - 1, -1, -1):
        sx, sy, sz, tx, ty, tz = Sw[i, 0], Sw[i, 1], Sw[i, 2], Sw[i, 3], Sw[i, 4], Sw[i, 5]
        nle[i] = sx * fw[i, 0] + sy * fw[i, 1] + sz * fw[i, 2] + tx * fw[i, 3] + ty * fw[i, 4] + tz * fw[i, 5]
        # the composite inertia (complete: children come after their parent) times S_i
        mc = cm[i]
        hx, hy, hz = ch[i, 0], ch[i, 1], ch[i, 2]
        e0, e1, e2 = _cross(hx, hy, hz, tx, ty, tz)
        f0, f1, f2 = mc * sx - e0, mc * sy - e1, mc * sz - e2
        e0, e1, e2 = _cross(hx, hy, hz, sx, sy, sz)
        n0 = e0 + cI[i, 0, 0] * tx + cI[i, 0, 1] * ty + cI[i, 0, 2] * tz
        n1 = e1 + cI[i, 1, 0] * tx + cI[i, 1, 1] * ty + cI[i, 1, 2] * tz
        n2 = e2 + cI[i, 2, 0] * tx + cI[i, 2, 1] * ty + cI[i, 2, 2] * tz
        j = i
        while j >= 0:
            val = Sw[j, 0] * f0 + Sw[j, 1] * f1 + Sw[j, 2] * f2 + Sw[j, 3] * n0 + Sw[j, 4] * n1 + Sw[j, 5] * n2
            M[i, j] = val
            M[j, i] = val
            j = parent[j]
        par = parent[i]
        if par >= 0:
            for r in range(6):
                fw[par, r] += fw[i, r]
            cm[par] += mc
            for r in range(3):
                ch[par, r] += ch[i, r]
                for c in range(3):
                    cI[par, r, c] += cI[i, r, c]


@njit(cache=True)
def chain_forward(x, tau, p):
    """Forward dynamics of eq. (1): accelerations ``[ab; ddq]`` (nv,) [m/s^2, rad/s^2].

    Parameters
    ----------
    x : ndarray, shape (2 nv,)
        State [m, rad, m/s, rad/s].
    tau : ndarray, shape (n,)
        Arm joint torques [N m].
    p : ChainParams
    """
    w = p.work
    _mass_bias(x, p, w.M, w.nle)
    f = passive_force(x, p.K_b, p.D_b, p.D_m)
    k = p.K_b.shape[0]
    for i in range(f.shape[0]):
        f[i] -= w.nle[i]
        if i >= k:
            f[i] += tau[i - k]
    cholesky_solve_inplace(w.M, f)
    return f


@njit(cache=True)
def _tip_pose(p):
    """Tip orientation (3, 3) and position (3,) [m] from the joint frames of the last :func:`_kinematics`."""
    w = p.work
    t = p.tip_joint
    R = np.empty((3, 3))
    pos = np.empty(3)
    Rt = w.R[t]
    for r in range(3):
        pos[r] = w.p[t, r] + Rt[r, 0] * p.tip_p[0] + Rt[r, 1] * p.tip_p[1] + Rt[r, 2] * p.tip_p[2]
        for c in range(3):
            R[r, c] = Rt[r, 0] * p.tip_R[0, c] + Rt[r, 1] * p.tip_R[1, c] + Rt[r, 2] * p.tip_R[2, c]
    return R, pos


@njit(cache=True)
def chain_terms(x, p):
    """Every term the controllers and the logger need, at state ``x`` (2 nv,): a :class:`~flexbase.structs.Terms`.

    The same terms as :func:`flexbase.dynamics.pinocchio.pinocchio_terms`:
    M (nv, nv), nle (nv,) with gravity, the tip Jacobian Jt (m, nv)
    (world-aligned, at the tip; for the pose task its last three rows are
    angular), its drift Jtdv (m,), the tip (m,) (position [m]; for the pose
    task then the rotation vector log3(R R0^T) [rad]), the arm's centre of
    mass (3,) [m], its Jacobian Jc (3, nv) and drift Jcdv (3,) [m/s^2].
    Every array is freshly allocated.
    """
    w = p.work
    nv = x.shape[0] // 2
    m = p.m
    M = np.empty((nv, nv))
    nle = np.empty(nv)
    _mass_bias(x, p, M, nle)
    R, pos = _tip_pose(p)
    px, py, pz = pos[0], pos[1], pos[2]
    Jt = np.zeros((m, nv))
    j = p.tip_joint
    while j >= 0:  # the tip's support: velocity of the tip point (v + w x p) and w
        S = w.S[j]
        e0, e1, e2 = _cross(S[3], S[4], S[5], px, py, pz)
        lin = (S[0] + e0, S[1] + e1, S[2] + e2)
        for r in range(min(m, 3)):
            Jt[r, j] = lin[r]
        if m == 6:
            Jt[3, j], Jt[4, j], Jt[5, j] = S[3], S[4], S[5]
        j = p.parent[j]
    # classical acceleration of the tip point: a + alpha x p + w x (v + w x p)
    V = w.v[p.tip_joint]
    Ac = w.a[p.tip_joint]
    e0, e1, e2 = _cross(V[3], V[4], V[5], px, py, pz)
    k0, k1, k2 = _cross(V[3], V[4], V[5], V[0] + e0, V[1] + e1, V[2] + e2)
    e0, e1, e2 = _cross(Ac[3], Ac[4], Ac[5], px, py, pz)
    drift = (Ac[0] + e0 + k0, Ac[1] + e1 + k1, Ac[2] + e2 + k2)
    Jtdv = np.empty(m)
    tip = np.empty(m)
    for r in range(min(m, 3)):
        Jtdv[r] = drift[r]
        tip[r] = pos[r]
    if m == 6:
        Jtdv[3], Jtdv[4], Jtdv[5] = Ac[3], Ac[4], Ac[5]
        psi = log3(mm(R, p.R0.T))
        tip[3], tip[4], tip[5] = psi[0], psi[1], psi[2]
    # the arm's centre of mass from its subtree's composite inertia; columns from the subtrees' composites
    root = p.arm_root
    total = w.cm[root]
    com = np.empty(3)
    for r in range(3):
        com[r] = w.ch[root, r] / total
    Jc = np.zeros((3, nv))
    for j in range(nv):
        src = p.com_src[j]
        if src >= 0:
            S = w.S[j]
            h = w.ch[src]
            e0, e1, e2 = _cross(S[3], S[4], S[5], h[0], h[1], h[2])
            mc = w.cm[src]
            Jc[0, j] = (mc * S[0] + e0) / total
            Jc[1, j] = (mc * S[1] + e1) / total
            Jc[2, j] = (mc * S[2] + e2) / total
    Jcdv = np.zeros(3)
    for i in range(nv):  # sum of m_i times each arm body's classical CoM acceleration
        if p.com_src[i] == i:
            V = w.v[i]
            Ac = w.a[i]
            cx, cy, cz = w.c[i, 0], w.c[i, 1], w.c[i, 2]
            e0, e1, e2 = _cross(V[3], V[4], V[5], cx, cy, cz)
            k0, k1, k2 = _cross(V[3], V[4], V[5], V[0] + e0, V[1] + e1, V[2] + e2)
            e0, e1, e2 = _cross(Ac[3], Ac[4], Ac[5], cx, cy, cz)
            f = p.mass[i] / total
            Jcdv[0] += f * (Ac[0] + e0 + k0)
            Jcdv[1] += f * (Ac[1] + e1 + k1)
            Jcdv[2] += f * (Ac[2] + e2 + k2)
    return Terms(M, nle, Jt, Jtdv, tip, com, Jc, Jcdv)


@njit(cache=True)
def _tip_rotation(x, p):
    _kinematics(x, p)
    return _tip_pose(p)[0]


def set_chain_orientation_origin(p: ChainParams, x: np.ndarray) -> None:
    """Measure the pose task's rotation vector from the tip orientation at state ``x`` (2 nv,): writes ``p.R0``."""
    p.R0[:] = _tip_rotation(np.asarray(x, dtype=float), p)
