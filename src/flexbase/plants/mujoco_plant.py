"""The independent second plant: the same robot handed to MuJoCo.

The robot becomes a MuJoCo model (:mod:`flexbase.plants.mujoco_model`: the
same inertias as the Pinocchio model, base joints with springs and dampers,
arm joints with damping) and MuJoCo's own RK4 integrates it.  Nothing of
flexbase's dynamics is used, so a run on this plant checks them.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..robots.model import Robot
from . import Plant
from .mujoco_model import MujocoModel, build_mujoco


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
