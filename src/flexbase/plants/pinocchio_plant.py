"""The default plant: eq. (1) in full, integrated by RK4.

The forward dynamics are the robot's compiled ones where they exist
(:func:`flexbase.dynamics.model_for`, held equal to Pinocchio by the tests),
else Pinocchio's ABA.
"""

from ..dynamics import model_for
from ..dynamics.loads import apply
from . import Plant
from .rk4 import make_rk4, rk4_params


def rk4_plant(robot, substeps: int, compiled: bool, payloads: int | None = None) -> Plant:
    """RK4 on the forward dynamics of ``robot`` with ``substeps`` steps per control step.

    ``payloads`` not None: the model carries loads (:func:`flexbase.dynamics.loads.apply`), any number of
    payloads.
    """
    model = model_for(robot, compiled, loads=payloads is not None)
    params = rk4_params(model.params, robot.k + robot.n, substeps)
    set_loads = None if payloads is None else lambda loads: apply(model, loads)
    return Plant("pinocchio", make_rk4(model.forward, model.compiled), params, model.compiled, set_loads)
