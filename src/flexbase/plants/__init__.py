"""Plants: what the controller's torques act on, behind one interface.

A :class:`Plant` steps the state one control step under a zero-order hold
on the torque: ``plant.step(x, tau, dt, plant.params) -> (x_next, acc)``,
``acc`` the accelerations ``[ab; ddq]`` at the start of the step (the
compiled RK4 returns its own arrays, which its next step overwrites).
``pinocchio`` integrates eq. (1) by RK4 (compiled where the dynamics are);
``mujoco`` hands the same robot to MuJoCo's own RK4.  :func:`make_plant`
builds either by name.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

#: The plant names of SPEC section 6.
PLANTS = ("pinocchio", "mujoco")


@dataclass(frozen=True)
class Plant:
    """One plant.

    Attributes
    ----------
    name : str
        ``pinocchio`` or ``mujoco``.
    step : callable
        ``step(x (2 nv,), tau (n,), dt [s], params) -> (x_next (2 nv,), acc (nv,))``.
    params : object
        What ``step`` needs (a model, its data, the substeps).
    compiled : bool
        Whether ``step`` is numba-compiled (then a compiled loop can call it).
    """

    name: str
    step: Callable
    params: Any
    compiled: bool


def make_plant(name: str, robot, dt: float, substeps: int, compiled: bool = True) -> Plant:
    """The plant called ``name`` for ``robot``, stepping ``dt`` [s] in ``substeps`` integration steps."""
    if name == "mujoco":
        from .mujoco_plant import mujoco_plant

        return mujoco_plant(robot, dt, substeps)
    from .pinocchio_plant import rk4_plant

    return rk4_plant(robot, substeps, compiled)
