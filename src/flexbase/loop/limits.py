"""Joint limits (SPEC section 8): the ``[limits]`` table and the limits that apply in a run.

URDF robots read their position, velocity and effort limits from the
unmodified URDF (:func:`flexbase.robots.build.joint_limits`); planar presets
have none.  ``[limits]`` says which of them a run applies: ``torque =
"urdf"`` saturates the joint torques at the URDF's effort like ``[simulation]
torque_limit``, which still wins; position and velocity limits are reported
(``summary.json`` ``joint_limits``) or, with ``on_violation = "stop"``, end
the run at the first sample outside them (status ``limit``).  Controllers
that keep them by construction (``respects_limits``) read them from
:class:`flexbase.structs.ControlInput`; a torque-kind law's ``prepare`` from
:attr:`flexbase.loop.setup.RunContext.limits`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..errors import FlexbaseError

#: Where a limit comes from: the URDF, or nowhere.
LIMIT_SOURCES = ("urdf", "none")
#: What a position or velocity limit violation does.
ON_VIOLATION = ("report", "stop")


@dataclass(frozen=True)
class LimitSettings:
    """The ``[limits]`` table.

    Attributes
    ----------
    position, velocity, torque : str
        ``urdf`` (the URDF's limits apply) or ``none`` (ignored).
    on_violation : str
        ``report``: the run goes on; ``stop``: it ends at the first sample outside a position or velocity
        limit, with status ``limit``.
    """

    position: str = "urdf"
    velocity: str = "urdf"
    torque: str = "urdf"
    on_violation: str = "report"

    def __post_init__(self):
        for key in ("position", "velocity", "torque"):
            if getattr(self, key) not in LIMIT_SOURCES:
                raise FlexbaseError(f"limits.{key}: unknown {getattr(self, key)!r}; allowed: "
                                    f"{', '.join(LIMIT_SOURCES)}")
        if self.on_violation not in ON_VIOLATION:
            raise FlexbaseError(f"limits.on_violation: unknown {self.on_violation!r}; allowed: "
                                f"{', '.join(ON_VIOLATION)}")

    @classmethod
    def from_table(cls, table) -> LimitSettings:
        """The settings of a ``[limits]`` table (a dict; None or absent keys: the defaults)."""
        if table is None:
            return cls()
        if isinstance(table, LimitSettings):
            return table
        if not isinstance(table, dict):
            raise FlexbaseError("limits: must be a table")
        keys = tuple(cls.__dataclass_fields__)
        for key in table:
            if key not in keys:
                raise FlexbaseError(f"limits.{key}: unknown key; allowed: {', '.join(keys)}")
        return cls(**table)

    def table(self) -> dict:
        """The ``[limits]`` table of these settings."""
        return {key: getattr(self, key) for key in self.__dataclass_fields__}


class RunLimits(NamedTuple):
    """The joint limits that apply in one run (inf: none), the arrays the loop and the controllers read.

    Attributes
    ----------
    names : tuple of str
        The arm joints.
    q_min, q_max : ndarray, shape (n,)
        Position limits [rad or m] (``-inf``, ``inf``: none).
    dq_max : ndarray, shape (n,)
        Speed limits [rad/s or m/s].
    tau_max : ndarray, shape (n,)
        Torque limits [N m or N]: ``[simulation] torque_limit`` if given, else the URDF's effort with
        ``torque = "urdf"``.
    stop : bool
        ``on_violation = "stop"``.
    """

    names: tuple
    q_min: np.ndarray
    q_max: np.ndarray
    dq_max: np.ndarray
    tau_max: np.ndarray
    stop: bool


def run_limits(robot, settings: LimitSettings, torque_limit: np.ndarray | None) -> RunLimits:
    """The limits of ``robot`` that ``settings`` and ``torque_limit`` (n,) [N m] or None apply."""
    from ..robots.build import joint_limits

    urdf = joint_limits(robot)
    n = robot.n
    none = np.full(n, np.inf)
    position = urdf.position if settings.position == "urdf" else np.full((n, 2), [-np.inf, np.inf])
    if torque_limit is not None:
        tau_max = np.asarray(torque_limit, dtype=float).copy()
    else:
        tau_max = urdf.effort.copy() if settings.torque == "urdf" else none.copy()
    return RunLimits(
        names=urdf.names, q_min=np.ascontiguousarray(position[:, 0]), q_max=np.ascontiguousarray(position[:, 1]),
        dq_max=urdf.velocity.copy() if settings.velocity == "urdf" else none.copy(), tau_max=tau_max,
        stop=settings.on_violation == "stop",
    )


def first_violation(limits: RunLimits, q: np.ndarray, dq: np.ndarray) -> str:
    """What is outside ``limits`` at joint angles ``q`` and speeds ``dq`` (n,), one phrase (empty: nothing)."""
    for j, name in enumerate(limits.names):
        if not limits.q_min[j] <= q[j] <= limits.q_max[j]:
            return (f"joint {name} outside its position limits [{limits.q_min[j]:g}, {limits.q_max[j]:g}] "
                    f"(q = {q[j]:.6g})")
        if abs(dq[j]) > limits.dq_max[j]:
            return f"joint {name} above its speed limit {limits.dq_max[j]:g} (dq = {dq[j]:.6g})"
    return ""
