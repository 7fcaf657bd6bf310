"""The signals a run logs, declared once: the loop's log, the result's attributes, ``timeseries.csv``'s columns.

:data:`SIGNALS` is the one declaration.  From it come the compiled loop's
:class:`LoopLog` (one array per logged signal, row i for logged sample i),
the :class:`~flexbase.loop.simulate.SimulationResult` attributes,
``timeseries.csv``'s columns (:func:`log_columns`: SPEC section 5's first and
in its order, then the 3-D and pose extras, then every other signal as
``<name>_1..`` or ``<name>``), the memory and CSV-size estimates of
:class:`~flexbase.loop.scenario.Scenario` and the columns ``flexbase
identify`` accepts.

To log one more signal: one :class:`Signal` in :data:`SIGNALS` and its write
in ``_loop`` (:mod:`flexbase.loop.kernels`, ``log.NAME[row] = ...``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Signal(NamedTuple):
    """One signal of a run.

    Attributes
    ----------
    name : str
        The :class:`LoopLog` field, the result's attribute and the CSV columns' stem.
    width : str, int or None
        Values per sample: a size name (``"k"``, ``"n"``, ``"m"``), a number, or None for a scalar.
    unit : str
        SI unit(s).
    description : str
        What it is.
    logged : bool
        Written by the compiled loop (else derived from the logged ones after the run, by
        :func:`flexbase.loop.simulate.simulate`).
    """

    name: str
    width: str | int | None
    unit: str
    description: str
    logged: bool = True


#: Every signal of a run, in the order of :class:`LoopLog`.
SIGNALS = (
    Signal("t", None, "s", "time of the sample"),
    Signal("xi", "k", "m or rad", "base deflection"),
    Signal("vb", "k", "m/s or rad/s", "base velocity"),
    Signal("ab", "k", "m/s^2 or rad/s^2", "base acceleration"),
    Signal("q", "n", "rad", "joint angles"),
    Signal("dq", "n", "rad/s", "joint velocities"),
    Signal("tau", "n", "N m", "joint torques held over the following step"),
    Signal("tip", "m", "m (, rad)",
            "actual tip (pose task: then the rotation vector of its orientation from its start)"),
    Signal("tip_des", "m", "m (, rad)", "desired tip"),
    Signal("det_jvs", None, "kg m^3 for paper-3r", "det J_vs, J_vs = [J; H_bm]"),
    Signal("b_b", None, "1/(kg m^3) for paper-3r", "the vibration-suppression scalar applied"),
    Signal("vs_active", None, "-", "1 while the vibration-suppression term is on"),
    Signal("arm_com", 3, "m", "centre of mass of the arm links, inertial frame"),
    Signal("arm_com_acc", 3, "m/s^2", "its acceleration"),
    Signal("tip_err", None, "m", "Euclidean norm of desired minus actual tip position", logged=False),
)

LoopLog = NamedTuple("LoopLog", [(s.name, np.ndarray) for s in SIGNALS if s.logged])
LoopLog.__doc__ = (
    "The signals the compiled loop logs, row i for logged sample i (time-first): one array per logged "
    ":data:`SIGNALS` entry, shape (N,) or (N, width).\n\nAttributes\n----------\n"
    + "".join(f"{s.name} : ndarray\n    {s.description} [{s.unit}].\n" for s in SIGNALS if s.logged)
)


def _width(signal: Signal, k: int, n: int, m: int) -> int:
    return 1 if signal.width is None else {"k": k, "n": n, "m": m}.get(signal.width, signal.width)


def allocate_log(N: int, k: int, n: int, m: int) -> LoopLog:
    """A zeroed :class:`LoopLog` of ``N`` rows for the sizes ``k``, ``n``, ``m``."""
    return LoopLog(*(np.zeros((N,) if s.width is None else (N, _width(s, k, n, m))) for s in SIGNALS if s.logged))


def log_width(k: int, n: int, m: int) -> int:
    """Values a :class:`LoopLog` row holds for the sizes ``k``, ``n``, ``m``."""
    return sum(_width(s, k, n, m) for s in SIGNALS if s.logged)


#: The signals that SPEC section 5 places (and names) itself; the others follow as ``<name>_1..`` or ``<name>``.
_SPEC = ("t", "xi", "vb", "ab", "q", "dq", "tau", "tip", "tip_des", "tip_err", "det_jvs", "b_b", "vs_active",
         "arm_com", "arm_com_acc")


def log_columns(k: int, n: int, m: int) -> list[tuple[str, str, int | None]]:
    """The columns of ``timeseries.csv`` for the sizes ``k``, ``n``, ``m``, in order: ``(column, signal, index)``.

    ``index`` is the component of the signal (None: a scalar signal).  SPEC
    section 5's columns first and in its order (a 3-D or pose task adds
    ``tip_z`` after ``tip_y`` and ``tip_des_z`` after ``tip_des_y``), then,
    after ``arm_com_ay``: for 3-D and pose tasks ``arm_com_z, arm_com_az``; for
    the pose task ``tip_r1..tip_r3, tip_des_r1..tip_des_r3``, the rotation
    vector of the tip orientation relative to its start (world frame) [rad];
    then every other signal of :data:`SIGNALS`.
    """
    axes = "xyz"[: min(m, 3)]
    cols = [("t", "t", None)]
    for name, size in (("xi", k), ("vb", k), ("ab", k), ("q", n), ("dq", n), ("tau", n)):
        cols += [(f"{name}_{j + 1}", name, j) for j in range(size)]
    for name in ("tip", "tip_des"):
        cols += [(f"{name}_{a}", name, j) for j, a in enumerate(axes)]
    cols += [(name, name, None) for name in ("tip_err", "det_jvs", "b_b", "vs_active")]
    cols += [(f"arm_com_{a}", "arm_com", j) for j, a in enumerate("xy")]
    cols += [(f"arm_com_a{a}", "arm_com_acc", j) for j, a in enumerate("xy")]
    if len(axes) == 3:
        cols += [("arm_com_z", "arm_com", 2), ("arm_com_az", "arm_com_acc", 2)]
    for name in ("tip", "tip_des"):
        cols += [(f"{name}_r{j - 2}", name, j) for j in range(3, m)]  # pose task
    for s in SIGNALS:
        if s.name not in _SPEC:
            width = _width(s, k, n, m)
            cols += [(s.name, s.name, None)] if s.width is None else [(f"{s.name}_{j + 1}", s.name, j)
                                                                     for j in range(width)]
    return cols
