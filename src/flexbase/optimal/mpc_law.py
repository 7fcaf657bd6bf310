"""``mpc``: the problem of ``optimal`` over a receding horizon, re-solved from the measured state as the run goes.

Every ``1 / mpc_rate`` seconds the problem of :mod:`flexbase.optimal.law` over the next ``horizon``
seconds (nodes of ``ocp_dt``, the tip reference the loop tracks at those times) is solved again from the
measured state by a few FDDP iterations (``iterations``; the first solve, from a kinematic guess,
``first_iterations``), warm-started from the previous solution shifted (:mod:`flexbase.optimal.mpc`); between
solves the latest solution's torques and feedback gains act, held per node.  A solve whose iterates go
non-finite leaves the previous solution acting (``ocp.failed_solves``).  summary.json's ``ocp`` reports the
solves (:data:`flexbase.loop.metrics.OCP_FIELDS`).

The defaults differ from ``optimal``'s where a short horizon needs it: a torque weight of 1e-2 (with 1e-4 the
0.3 s horizon swings the nearly free self-motion and excites the base after the path) and no settle weight (a
horizon that suddenly sees the heavy weight acts impulsively at the path's end).

The horizon's solver is Python (Crocoddyl around Pinocchio): ``torque`` calls it through ``numba.objmode``,
finding the run's :class:`~flexbase.optimal.mpc.RecedingHorizon` by the handle in its parameters.
"""

from __future__ import annotations

import itertools
import weakref
from dataclasses import replace
from typing import NamedTuple

import numpy as np
from numba import objmode

from .._jit import jit
from ..controllers.base import ControlLaw, Gain
from ..structs import TorqueOutput
from .law import OCP_GAINS, weights

_DEFAULTS = {"torque_weight": 1e-2, "settle_weight": 1.0}
GAINS = (
    Gain("horizon", "s", "length of the receding horizon", default=0.3),
    Gain("mpc_rate", "Hz", "solves per second", default=100.0),
    *(replace(g, default=_DEFAULTS.get(g.name, g.default)) for g in OCP_GAINS),
    Gain("iterations", "-", "FDDP iterations per solve, warm-started", default=2.0),
    Gain("first_iterations", "-", "FDDP iterations of the first solve, from a kinematic guess", default=50.0),
)


class MpcParams(NamedTuple):
    """What ``mpc``'s ``torque`` receives.

    Attributes
    ----------
    handle : int
        The run's :class:`~flexbase.optimal.mpc.RecedingHorizon` in :data:`_HORIZONS`.
    token : ndarray, shape (1,)
        Held by the run's parameters: when they are gone, so is the horizon (``weakref.finalize``).
    """

    handle: int
    token: np.ndarray


#: The receding horizons of the runs alive, by handle.
_HORIZONS: dict = {}
_HANDLES = itertools.count()


def prepare(run) -> MpcParams:
    """The run's receding horizon (module docstring), registered under a new handle."""
    from .mpc import RecedingHorizon
    from .solve import Setup

    setup = Setup.from_run(run)
    g = run.gains
    dt = setup.stride(g["ocp_dt"]) * setup.control_dt
    horizon = RecedingHorizon(setup, g["horizon"], g["mpc_rate"], dt, weights(g, dt)._replace(terminal=g["horizon"]),
                              int(round(g["iterations"])), int(round(g["first_iterations"])))
    handle = next(_HANDLES)
    _HORIZONS[handle] = horizon
    p = MpcParams(handle, np.zeros(1))
    weakref.finalize(p.token, _HORIZONS.pop, handle, None)
    return p


def _torque(handle: int, t: float, x: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(_HORIZONS[handle].torque(t, x), dtype=float)


@jit
def torque(inp, p):
    with objmode(tau="float64[::1]"):
        tau = _torque(p.handle, inp.t, inp.x)
    return TorqueOutput(tau, True)


def report(p: MpcParams) -> dict:
    """summary.json's ``ocp`` (:data:`flexbase.loop.metrics.OCP_FIELDS`)."""
    return {"ocp": _HORIZONS[p.handle].report()}


def reset(p: MpcParams) -> None:
    """The horizon starts again: no solution, no solves."""
    _HORIZONS[p.handle].reset()


CONTROLLER = ControlLaw(
    name="mpc",
    description="The problem of optimal over a receding horizon, re-solved at mpc_rate from the measured state "
                "(Crocoddyl, warm-started), its feedback gains in between",
    kind="torque",
    torque=torque,
    prepare=prepare,
    report=report,
    reset=reset,
    gains=GAINS,
    tracks_exactly=False,  # the tip is held to the path by a cost
    respects_limits=False,  # the planned torques keep the torque limits (box-FDDP); the feedback about them may not
)
