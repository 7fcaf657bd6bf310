"""The independent second plant: the same robot handed to MuJoCo.

The robot description is written as an MJCF model (base slide joints with
springs and dampers, arm hinges with damping, the same inertias as the
Pinocchio model) and MuJoCo's own RK4 integrates it.  Nothing of
flexbase's dynamics is used, so a run on this plant checks them.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ..dynamics.pinocchio import planar_bodies
from ..errors import FlexbaseError
from ..robots.model import Robot
from . import Plant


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


@dataclass
class MujocoModel:
    """A compiled MuJoCo model and its data, with the sizes the plant needs."""

    model: mujoco.MjModel
    data: mujoco.MjData
    k: int
    substeps: int


def build_mujoco(robot: Robot, timestep: float, substeps: int = 1) -> MujocoModel:
    """The MuJoCo model of ``robot``, integrating at ``timestep / substeps`` [s].

    Raises
    ------
    FlexbaseError
        For coupled (non-diagonal) K_b or D_b: MuJoCo's joint springs and dampers are per joint.
    """
    if np.any(robot.K_b != np.diag(np.diag(robot.K_b))) or np.any(robot.D_b != np.diag(np.diag(robot.D_b))):
        raise FlexbaseError("plant: mujoco takes only diagonal base stiffness and damping (joint springs); "
                            "use plant = pinocchio for coupled K_b or D_b")
    if robot.planar is not None:
        xml = planar_mjcf(robot, timestep / substeps)
        model = mujoco.MjModel.from_xml_string(xml)
    else:
        from ..robots.urdf import urdf_mujoco

        model = urdf_mujoco(robot, timestep / substeps)
    return MujocoModel(model=model, data=mujoco.MjData(model), k=robot.k, substeps=substeps)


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


def mujoco_step(x, tau, dt, mm: MujocoModel):
    """One control step on MuJoCo under a zero-order hold on ``tau`` (n,) [N m]."""
    m, d = mm.model, mm.data
    nv = m.nv
    d.qpos[:] = x[:nv]
    d.qvel[:] = x[nv:]
    d.qfrc_applied[: mm.k] = 0.0
    d.qfrc_applied[mm.k :] = tau
    mujoco.mj_forward(m, d)
    acc = d.qacc.copy()
    for _ in range(mm.substeps):
        mujoco.mj_step(m, d)
    return np.concatenate((d.qpos, d.qvel)), acc


def mujoco_plant(robot: Robot, dt: float, substeps: int) -> Plant:
    """The MuJoCo plant of ``robot``: MuJoCo's RK4 at ``dt / substeps`` [s]."""
    return Plant("mujoco", mujoco_step, build_mujoco(robot, dt, substeps), False)
