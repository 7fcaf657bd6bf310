"""The default plant: eq. (1) in full, integrated by RK4.

Planar chains take the compiled path of :mod:`flexbase.planar` (held equal to
Pinocchio by the tests); every other robot calls Pinocchio's ABA.
"""

from numba import njit

from ..dynamics import build_pinocchio, pinocchio_forward
from ..model import Robot
from ..planar import planar_forward, planar_params
from .rk4 import rk4


@njit(cache=True)
def compiled_step(x, tau, dt, params):
    """One control step of a planar chain; ``params = (planar_params, substeps)``."""
    return rk4(planar_forward, params[0], x, tau, dt, params[1])


def pinocchio_step(x, tau, dt, params):
    """One control step by Pinocchio's ABA; ``params = (PinocchioModel, substeps)``."""
    return rk4.py_func(pinocchio_forward, params[0], x, tau, dt, params[1])


def make_plant(robot: Robot, substeps: int, compiled: bool):
    """``(step, params, is_compiled)`` for ``robot``."""
    if compiled and robot.compiled:
        return compiled_step, (planar_params(robot), substeps), True
    return pinocchio_step, (build_pinocchio(robot), substeps), False
