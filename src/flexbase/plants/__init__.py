"""Plants: what the controller's torques act on, behind one interface.

A :class:`Plant` steps the state one control step under a zero-order hold
on the torque: ``plant.step(x, tau, dt, plant.params) -> (x_next, acc)``,
``acc`` the accelerations ``[ab; ddq]`` at the start of the step (the
compiled RK4 returns its own arrays, which its next step overwrites).
``pinocchio`` integrates eq. (1) by RK4 (compiled where the dynamics are);
``mujoco`` hands the same robot to MuJoCo's own RK4.  Each is declared once
in :data:`PLANTS`; :func:`make_plant` builds one by name.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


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
    set_loads : callable or None
        ``set_loads(loads)``: from now on the plant carries ``loads``
        (:class:`flexbase.dynamics.loads.Loads`: its payloads, its external forces); None for a plant
        built without loads (:func:`make_plant`).
    """

    name: str
    step: Callable
    params: Any
    compiled: bool
    set_loads: Callable | None = None


@dataclass(frozen=True)
class PlantType:
    """One plant of :data:`PLANTS`.

    Attributes
    ----------
    name : str
        The scenario's ``plant`` value.
    description : str
        One line.
    make : callable
        ``make(robot, dt [s], substeps, compiled, payloads) -> Plant`` (``payloads``: see :func:`make_plant`).
    """

    name: str
    description: str
    make: Callable


def _rk4(robot, dt: float, substeps: int, compiled: bool, payloads: int | None) -> Plant:
    from .pinocchio_plant import rk4_plant

    return rk4_plant(robot, substeps, compiled, payloads)


def _mujoco(robot, dt: float, substeps: int, compiled: bool, payloads: int | None) -> Plant:
    from .mujoco_plant import mujoco_plant

    return mujoco_plant(robot, dt, substeps, payloads)


#: Every plant by name (SPEC section 6).
PLANTS = {
    "pinocchio": PlantType("pinocchio", "eq. (1) integrated by RK4 (compiled where the dynamics are)", _rk4),
    "mujoco": PlantType("mujoco", "the same robot as an MJCF model, integrated by MuJoCo's RK4", _mujoco),
}


def make_plant(name: str, robot, dt: float, substeps: int, compiled: bool = True, payloads: int | None = None
               ) -> Plant:
    """The plant called ``name`` (:data:`PLANTS`) for ``robot``, stepping ``dt`` [s] in ``substeps`` integration
    steps.

    ``payloads``: None for a plant without loads, else one that can carry up to
    that many payloads at once and external forces (``Plant.set_loads``).
    """
    return PLANTS[name].make(robot, dt, substeps, compiled, payloads)
