"""A robot as a MuJoCo model, built independently of flexbase's dynamics: the one place MuJoCo models are made.

A planar chain is written as MJCF (:func:`planar_mjcf`: base slide joints with
springs and dampers, arm hinges with damping, the same inertias as the
Pinocchio model); a URDF robot is MuJoCo's reading of the same normalised URDF
(:func:`flexbase.robots.urdf_xml.urdf_text`) on the same mount
(:func:`urdf_mujoco`).  :func:`build_mujoco` makes either, with its data.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ..dynamics.pinocchio import planar_bodies
from ..errors import FlexbaseError
from ..robots.build import urdf_model
from ..robots.model import MOUNT_AXES, PLATFORM, Mount, Robot
from ..robots.urdf_xml import urdf_text


def _num(a) -> str:
    return repr(float(a))


def _vec(v) -> str:
    return " ".join(_num(a) for a in v)


def planar_mjcf(robot: Robot, timestep: float) -> str:
    """MJCF text of a planar chain robot."""
    chain = robot.planar
    bodies = planar_bodies(robot)
    base_joints = "".join(
        f'<joint name="base_{j + 1}" type="slide" axis="{_vec([a[0], a[1], 0.0])}" '
        f'stiffness="{_num(robot.K_b[j, j])}" damping="{_num(robot.D_b[j, j])}" springref="0"/>'
        for j, a in enumerate(chain.base_axes)
    )
    mass, com, diag = bodies[0]
    xml = f'<body name="base">{base_joints}<inertial pos="{_vec(com)}" mass="{_num(mass)}" diaginertia="{_vec(diag)}"/>'
    close = "</body>"
    pos = 0.0
    for i, (mass, com, diag) in enumerate(bodies[1:]):
        xml += (
            f'<body name="link_{i + 1}" pos="{_num(pos)} 0 0">'
            f'<joint name="joint_{i + 1}" type="hinge" axis="0 0 1" damping="{_num(robot.D_m[i])}"/>'
            f'<inertial pos="{_vec(com)}" mass="{_num(mass)}" diaginertia="{_vec(diag)}"/>'
        )
        close += "</body>"
        pos = float(chain.link_lengths[i])
    xml += f'<site name="{robot.tip_frame}" pos="{_num(pos)} 0 0"/>' + close
    return (
        '<mujoco model="flexbase"><compiler angle="radian" inertiafromgeom="false"/>'
        f'<option timestep="{_num(timestep)}" integrator="RK4" gravity="{_vec(robot.gravity)}">'
        '<flag contact="disable"/></option>'
        f"<worldbody>{xml}</worldbody></mujoco>"
    )


#: The massless body at the tip point that takes a tip force (``xfrc_applied`` acts at a body's centre of mass).
TIP_LOAD_BODY = "flexbase_tip_load"
#: The bodies fixed to the tip frame that take the payloads, massless until one is attached (+ ``_1``, ``_2``, ..).
PAYLOAD_BODY = "flexbase_payload"


@dataclass
class MujocoModel:
    """A compiled MuJoCo model and its data, with the sizes the plant needs.

    Attributes
    ----------
    model, data : mujoco.MjModel, mujoco.MjData
    k : int
        Base directions.
    substeps : int
        MuJoCo steps per control step.
    base_force : ndarray, shape (k,)
        Generalized force on the base coordinates that every step applies [N or N m].
    tip_body : int
        The :data:`TIP_LOAD_BODY` (-1: built without loads).
    payload_bodies : tuple of int
        The :data:`PAYLOAD_BODY` bodies.
    """

    model: mujoco.MjModel
    data: mujoco.MjData
    k: int
    substeps: int
    base_force: np.ndarray
    tip_body: int = -1
    payload_bodies: tuple = ()


def _add_load_bodies(spec, tip_frame: str, payloads: int) -> None:
    """Add to ``spec`` the massless :data:`TIP_LOAD_BODY` and ``payloads`` :data:`PAYLOAD_BODY` bodies, each
    fixed at the tip site's pose on its body (a body welded at the tip: its mass is set when a payload attaches)."""
    site = spec.site(tip_frame)
    for name in (TIP_LOAD_BODY, *(f"{PAYLOAD_BODY}_{i + 1}" for i in range(payloads))):
        site.parent.add_body(name=name, pos=site.pos, quat=site.quat, mass=0.0, ipos=[0.0, 0.0, 0.0],
                             explicitinertial=True, inertia=[0.0, 0.0, 0.0])


def build_mujoco(robot: Robot, timestep: float, substeps: int = 1, payloads: int | None = None) -> MujocoModel:
    """The MuJoCo model of ``robot``, integrating at ``timestep / substeps`` [s].

    ``payloads`` not None: with the bodies that carry loads
    (:func:`flexbase.plants.mujoco_plant.mujoco_loads`), up to that many payloads at once.

    Raises
    ------
    FlexbaseError
        For coupled (non-diagonal) K_b or D_b: MuJoCo's joint springs and dampers are per joint; for a
        model MuJoCo cannot compile (a moving body without mass).
    """
    if np.any(robot.K_b != np.diag(np.diag(robot.K_b))) or np.any(robot.D_b != np.diag(np.diag(robot.D_b))):
        raise FlexbaseError("plant: mujoco takes only diagonal base stiffness and damping (joint springs); "
                            "use plant = pinocchio for coupled K_b or D_b")
    if robot.planar is not None:
        spec = mujoco.MjSpec.from_string(planar_mjcf(robot, timestep / substeps))
    else:
        spec = urdf_mujoco(robot, timestep / substeps)
    if payloads is not None:
        _add_load_bodies(spec, robot.tip_frame, payloads)
    try:
        model = spec.compile()
    except ValueError as exc:
        name = robot.urdf.name if robot.urdf else robot.name
        raise FlexbaseError(f"plant: MuJoCo cannot build {name}: {str(exc).splitlines()[0]} "
                            "(MuJoCo needs mass on every moving body; allowed: declare the base with [mount], "
                            "or plant = pinocchio)") from None
    bodies = () if payloads is None else tuple(model.body(f"{PAYLOAD_BODY}_{i + 1}").id for i in range(payloads))
    model.body_sameframe[list(bodies)] = 0  # their centre of mass moves off the body frame when a payload attaches
    return MujocoModel(model=model, data=mujoco.MjData(model), k=robot.k, substeps=substeps,
                       base_force=np.zeros(robot.k), tip_body=-1 if payloads is None else model.body(TIP_LOAD_BODY).id,
                       payload_bodies=bodies)


def mass_and_bias(mm: MujocoModel, x: np.ndarray):
    """MuJoCo's mass matrix (nv, nv) and bias forces (nv,) at state ``x`` (for the tests)."""
    m, d = mm.model, mm.data
    nv = m.nv
    d.qpos[:] = x[:nv]
    d.qvel[:] = x[nv:]
    mujoco.mj_forward(m, d)
    M = np.zeros((nv, nv))
    mujoco.mj_fullM(m, d, M)
    return M, d.qfrc_bias.copy()


def urdf_mujoco(robot: Robot, timestep: float):
    """The MuJoCo model of a URDF robot, integrating at ``timestep`` [s] by RK4, as a spec that
    :func:`build_mujoco` compiles.

    Built from the same normalised URDF (:func:`flexbase.robots.urdf_xml.urdf_text`) on the same
    mount (:func:`_mount_mujoco`); the base joints get their springs
    (``stiffness``, ``springref = 0``) and dampers, the arm joints their
    damping, joint limits, friction, armature and contacts are off, and a
    site named like the tip frame marks the tip (on the link that carries
    it, at the frame's placement).  K_b and D_b must be diagonal (checked by
    :func:`build_mujoco`).
    """
    import pinocchio as pin

    model, tip, _ = urdf_model(robot)
    spec = mujoco.MjSpec.from_string(urdf_text(robot, mujoco_compiler=True))
    if robot.mount is not None:
        spec = _mount_mujoco(spec, robot.mount)
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.gravity = robot.gravity
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    pin_names = list(model.names[1:])
    names = [j.name for j in spec.joints]
    if names != pin_names:
        raise FlexbaseError(f"urdf: MuJoCo orders the joints {names}, Pinocchio {pin_names}; cannot pair them")
    for i, joint in enumerate(spec.joints):
        joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        joint.frictionloss = 0.0
        joint.armature = 0.0
        joint.springref = 0.0
        base = i < robot.k
        # linear coefficient first (MuJoCo 4 takes up to three polynomial coefficients)
        joint.stiffness = [robot.K_b[i, i] if base else 0.0, 0.0, 0.0]
        joint.damping = [robot.D_b[i, i] if base else robot.D_m[i - robot.k], 0.0, 0.0]
    frame = model.frames[tip]
    link = next(f for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint == frame.parentJoint)
    offset = link.placement.actInv(frame.placement)
    quat = pin.Quaternion(offset.rotation)
    spec.body(link.name).add_site(name=robot.tip_frame, pos=offset.translation, quat=[quat.w, quat.x, quat.y, quat.z])
    return spec


def _mount_mujoco(arm, mount: Mount):
    """A MuJoCo spec of ``mount`` with the spec ``arm`` (of the normalised URDF) attached to its platform.

    MuJoCo applies the joints of one body in order, each along or about its
    axis of the frame left by the previous one: the platform body carries all
    k mount joints, the chain of k links (massless but the last) Pinocchio reads from
    :func:`flexbase.robots.urdf_xml.urdf_text`.
    """
    import pinocchio as pin

    host = mujoco.MjSpec()
    origin = _pose(mount.origin)
    quat = pin.Quaternion(origin.rotation)
    inertia = mount.inertia
    platform = host.worldbody.add_body(name=PLATFORM, pos=origin.translation, quat=[quat.w, quat.x, quat.y, quat.z],
                                       mass=mount.mass, ipos=[0.0, 0.0, 0.0], explicitinertial=True,
                                       fullinertia=[inertia[0, 0], inertia[1, 1], inertia[2, 2],
                                                    inertia[0, 1], inertia[0, 2], inertia[1, 2]])
    for axis, name in zip(mount.axes, mount.joints):
        kind, direction = MOUNT_AXES[axis]
        platform.add_joint(name=name, axis=direction,
                           type=mujoco.mjtJoint.mjJNT_SLIDE if kind == "prismatic" else mujoco.mjtJoint.mjJNT_HINGE)
    prefix = "urdf:"  # MuJoCo warns about (and logs to a file) an empty one; the URDF's names are restored below
    host.attach(arm, frame=platform.add_frame(), prefix=prefix)
    for element in (*host.bodies, *host.joints):
        element.name = element.name.removeprefix(prefix)
    return host


def _pose(pose: np.ndarray):
    """x y z [m] roll pitch yaw [rad] (6,) as a Pinocchio SE3."""
    import pinocchio as pin

    return pin.SE3(pin.rpy.rpyToMatrix(pose[3:]), pose[:3].copy())
