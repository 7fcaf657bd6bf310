"""Dynamics of eq. (1): Pinocchio (the reference of record), the compiled chains, small linear algebra.

:func:`model_for` picks, for a robot, the functions the loop and the plant
call: ``terms(x, params) -> Terms`` and ``forward(x, tau, params, out) -> out`` (accelerations into ``out``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Model:
    """A robot's dynamics as the loop uses them.

    Attributes
    ----------
    terms : callable
        ``terms(x (2 nv,), params) -> flexbase.structs.Terms``.
    forward : callable
        ``forward(x (2 nv,), tau (n,), params, out (nv,)) -> out``, eq. (1) with the base's springs and dampers:
        the accelerations ``[ab; ddq]`` written into ``out``.
    params : object
        What both take.
    compiled : bool
        Whether both are numba-compiled.
    pinocchio : PinocchioModel or None
        The reference model the terms come from or are held equal to; None for the compiled planar
        chains (:func:`flexbase.dynamics.pinocchio.build_pinocchio` builds theirs).
    with_work : callable or None
        Compiled: ``with_work(fields) -> params`` from every field of ``params`` but its last
        ``work_fields`` (the scratch arrays), with fresh scratch arrays; a caller from Python passes fewer arrays.
    work_fields : int
        How many fields at the end of ``params`` are scratch arrays.
    """

    terms: Callable
    forward: Callable
    params: Any
    compiled: bool
    pinocchio: Any
    with_work: Callable | None = None
    work_fields: int = 1


def model_for(robot, compiled: bool = True, loads: bool = False) -> Model:
    """The dynamics of ``robot``: compiled when ``compiled``, else Pinocchio from Python.

    Compiled: planar chains without gravity by :mod:`flexbase.dynamics.planar`, every other
    robot by :mod:`flexbase.dynamics.chain` (both held equal to Pinocchio by the tests).
    ``loads``: a model that can carry payloads and external forces (:mod:`flexbase.dynamics.loads`):
    a planar chain then runs on the compiled tree too.
    """
    if compiled and robot.planar is not None and not robot.gravity.any() and not loads:
        from .planar import WORK_FIELDS, planar_forward, planar_params, planar_terms, planar_with_work

        return Model(planar_terms, planar_forward, planar_params(robot), True, None, planar_with_work, WORK_FIELDS)
    from .pinocchio import build_pinocchio, pinocchio_forward, pinocchio_terms

    pm = build_pinocchio(robot)
    if compiled:
        from .chain import chain_forward, chain_params, chain_terms, chain_with_work

        return Model(chain_terms, chain_forward, chain_params(pm), True, pm, chain_with_work)
    return Model(pinocchio_terms, pinocchio_forward, pm, False, pm)
