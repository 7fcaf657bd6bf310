"""The independent second plant: the same robot handed to MuJoCo.

The robot becomes a MuJoCo model (:mod:`flexbase.plants.mujoco_model`: the
same inertias as the Pinocchio model, base joints with springs and dampers,
arm joints with damping) and MuJoCo's own RK4 integrates it.  Nothing of
flexbase's dynamics is used, so a run on this plant checks them.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..errors import FlexbaseError
from ..robots.model import Robot
from . import Plant
from .mujoco_model import MujocoModel, build_mujoco


def mujoco_loads(mm: MujocoModel, loads) -> None:
    """From now on ``mm`` carries ``loads`` (:class:`flexbase.dynamics.loads.Loads`).

    The base force is added to every step's applied generalized force, the
    tip force is ``xfrc_applied`` of the massless body at the tip point (so
    MuJoCo applies it there at every RK4 stage), and payload i gives its mass,
    centre of mass and principal inertia to the i-th payload body (the others
    massless).
    """
    m = mm.model
    if len(loads.payloads) > len(mm.payload_bodies):
        raise FlexbaseError(f"payload: the MuJoCo plant was built for {len(mm.payload_bodies)} payloads at once, got "
                            f"{len(loads.payloads)}")
    mm.base_force[:] = loads.base_force
    mm.data.xfrc_applied[mm.tip_body, :3] = loads.tip_force
    for i, body in enumerate(mm.payload_bodies):
        if i < len(loads.payloads):
            p = loads.payloads[i]
            principal, axes = np.linalg.eigh(np.asarray(p.inertia, dtype=float))
            if np.linalg.det(axes) < 0:
                axes[:, 0] = -axes[:, 0]
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, axes.flatten())
            m.body_mass[body], m.body_ipos[body] = p.mass, p.com
            m.body_inertia[body], m.body_iquat[body] = principal, quat
        else:
            m.body_mass[body], m.body_inertia[body] = 0.0, 0.0


def mujoco_step(x, tau, dt, mm: MujocoModel):
    """One control step on MuJoCo under a zero-order hold on ``tau`` (n,) [N m]."""
    m, d = mm.model, mm.data
    nv = m.nv
    d.qpos[:] = x[:nv]
    d.qvel[:] = x[nv:]
    d.qfrc_applied[: mm.k] = mm.base_force
    d.qfrc_applied[mm.k :] = tau
    mujoco.mj_forward(m, d)
    acc = d.qacc.copy()
    for _ in range(mm.substeps):
        mujoco.mj_step(m, d)
    return np.concatenate((d.qpos, d.qvel)), acc


def mujoco_plant(robot: Robot, dt: float, substeps: int, payloads: int | None = None) -> Plant:
    """The MuJoCo plant of ``robot``: MuJoCo's RK4 at ``dt / substeps`` [s] (``payloads``: :func:`build_mujoco`)."""
    mm = build_mujoco(robot, dt, substeps, payloads)
    return Plant("mujoco", mujoco_step, mm, False, None if payloads is None else lambda loads: mujoco_loads(mm, loads))
