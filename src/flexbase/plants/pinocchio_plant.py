"""The default plant: eq. (1) in full, integrated by RK4.

The forward dynamics are the robot's compiled ones where they exist
(:func:`flexbase.dynamics.model_for`, held equal to Pinocchio by the tests),
else Pinocchio's ABA.
"""

from ..dynamics import model_for
from . import Plant
from .rk4 import make_rk4, rk4_params


def rk4_plant(robot, substeps: int, compiled: bool) -> Plant:
    """RK4 on the forward dynamics of ``robot`` with ``substeps`` steps per control step."""
    model = model_for(robot, compiled)
    params = rk4_params(model.params, robot.k + robot.n, substeps)
    return Plant("pinocchio", make_rk4(model.forward, model.compiled), params, model.compiled)
