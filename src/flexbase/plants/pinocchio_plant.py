"""The default plant: eq. (1) in full, integrated by RK4.

Planar chains take the compiled path of :mod:`flexbase.dynamics.planar` (held equal to
Pinocchio by the tests); every other robot calls Pinocchio's ABA.
"""

from ..dynamics.pinocchio import build_pinocchio, pinocchio_forward
from ..robots.model import Robot
from ..dynamics.planar import planar_forward, planar_params
from .rk4 import make_rk4


def make_plant(robot: Robot, substeps: int, compiled: bool):
    """``(step, params, is_compiled)`` for ``robot``: compiled for planar chains, else Pinocchio's ABA."""
    if compiled and robot.compiled:
        return make_rk4(planar_forward, True), (planar_params(robot), substeps), True
    return make_rk4(pinocchio_forward, False), (build_pinocchio(robot), substeps), False
