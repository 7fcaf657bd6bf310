"""What acts on a robot besides its joint torques: payloads carried at the tip and external forces.

A payload is a rigid body fixed to the tip frame: carrying it adds its
spatial inertia to the body that carries the tip frame (Pinocchio's
``Inertia`` sum, the payload placed by the tip frame's placement), in the
Pinocchio model and, where the model is compiled, in the compiled chain's
body parameters, in place.  External forces (disturbances) are a
generalized force on the base coordinates and a world-frame force at the tip
point, written into the model's ``load`` array, which its forward dynamics
apply (:func:`flexbase.dynamics.pinocchio.pinocchio_forward`,
:func:`flexbase.dynamics.chain.chain_forward`).  The models that carry loads
are those of :func:`flexbase.dynamics.model_for` with ``loads=True`` (a
planar chain then runs on the compiled tree, which carries them).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Payload(NamedTuple):
    """A rigid body fixed to the tip frame.

    Attributes
    ----------
    mass : float
        [kg], > 0.
    com : ndarray, shape (3,)
        Its centre of mass in the tip frame [m].
    inertia : ndarray, shape (3, 3)
        Its rotational inertia about the centre of mass, tip frame axes [kg m^2].
    """

    mass: float
    com: np.ndarray
    inertia: np.ndarray


class Loads(NamedTuple):
    """Everything that acts on a robot besides its joint torques, over one stretch of time.

    Attributes
    ----------
    base_force : ndarray, shape (k,)
        Generalized force on the base coordinates [N or N m].
    tip_force : ndarray, shape (3,)
        Force at the tip point, world frame [N].
    payloads : tuple of Payload
        The bodies carried at the tip.
    """

    base_force: np.ndarray
    tip_force: np.ndarray
    payloads: tuple


def no_loads(k: int) -> Loads:
    """Nothing but the joint torques, for a robot of ``k`` base coordinates."""
    return Loads(np.zeros(k), np.zeros(3), ())


def carry(model, payloads) -> None:
    """Make ``model`` (:class:`flexbase.dynamics.Model` built with ``loads=True``) carry exactly ``payloads``.

    The tip body's inertia becomes its own (``PinocchioModel.tip_body``) plus
    every payload's, placed by the tip frame's placement in that body.
    """
    import pinocchio as pin

    pm = model.pinocchio
    frame = pm.model.frames[pm.tip_id]
    total = pin.Inertia(pm.tip_body)
    for p in payloads:
        total = total + frame.placement.act(pin.Inertia(float(p.mass), np.asarray(p.com, dtype=float),
                                                        np.asarray(p.inertia, dtype=float)))
    joint = frame.parentJoint
    pm.model.inertias[joint] = total
    if model.compiled:  # the compiled chain's body of that joint (its joint numbers are Pinocchio's minus one)
        params = model.params
        params.mass[joint - 1] = total.mass
        params.com[joint - 1] = total.lever
        params.inertia[joint - 1] = total.inertia


def apply(model, loads: Loads) -> None:
    """Make ``model`` (built with ``loads=True``) carry ``loads.payloads`` and apply its external forces."""
    carry(model, loads.payloads)
    k = len(loads.base_force)
    model.pinocchio.load[:k] = loads.base_force
    model.pinocchio.load[k:] = loads.tip_force
