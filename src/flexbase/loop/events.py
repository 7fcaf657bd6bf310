"""Disturbances and payloads (SPEC section 8): the ``[[disturbance]]`` and ``[[payload]]`` tables, and when each acts.

A disturbance is a rectangular pulse of force on the base (a generalized
force on the k base coordinates) or at the tip point (a world-frame force),
added to the plant's generalized force; the controller is not told.  A
payload is a rigid body fixed to the tip frame from ``attach`` to
``release``; the plant always carries it, the controller's model too when it
is ``known``.  Both act on whole control steps: a pulse from ``start`` to
``start + duration`` is on during the steps from the sample nearest ``start``
to the one nearest its end (so it delivers ``force`` times that many steps
of ``dt``), and a payload is carried from the sample nearest ``attach`` to
the one nearest ``release``.  :func:`schedule` lists the stretches of samples
over which nothing changes, each with what the plant and the controller's
model carry (:class:`flexbase.dynamics.loads.Loads`); the loop runs them
one after the other and changes the models' parameters between them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..dynamics.loads import Loads, Payload
from ..errors import FlexbaseError
from ..values import as_float_array, check_finite_positive, inertia_matrix, scalar

#: Where a disturbance acts (``[[disturbance]] on``).
DISTURBANCE_ON = ("base", "tip")
_DISTURBANCE_KEYS = ("on", "force", "start", "duration")
_PAYLOAD_KEYS = ("mass", "com", "inertia", "attach", "release", "known")


@dataclass(frozen=True)
class Disturbance:
    """One ``[[disturbance]]`` table: a rectangular pulse of force.

    Attributes
    ----------
    on : str
        ``base``: a generalized force on the k base coordinates [N or N m]; ``tip``: a world-frame
        force at the tip point [N].
    force : ndarray, shape (k,) or (3,)
        The force while the pulse is on.
    start, duration : float
        When it starts [s], >= 0, and how long it lasts [s], > 0.
    """

    on: str
    force: np.ndarray
    start: float
    duration: float


@dataclass(frozen=True)
class CarriedPayload:
    """One ``[[payload]]`` table: a body fixed to the tip frame for a while.

    Attributes
    ----------
    body : Payload
        Its mass [kg], centre of mass in the tip frame [m] and inertia about it, tip frame axes [kg m^2].
    attach : float
        When it is attached [s] (0: carried from the start, the equilibrium start included).
    release : float or None
        When it is released [s] (None: carried to the end).
    known : bool
        The controller's model carries it too.
    """

    body: Payload
    attach: float
    release: float | None
    known: bool


def _table(label: str, table, keys: tuple, required: tuple) -> dict:
    if not isinstance(table, dict):
        raise FlexbaseError(f"{label}: must be a table ([[{label.split('[')[0]}]])")
    for key in table:
        if key not in keys:
            raise FlexbaseError(f"{label}.{key}: unknown key; allowed: {', '.join(keys)}")
    optional = [k for k in keys if k not in required]
    for key in required:
        if key not in table:
            raise FlexbaseError(f"{label}.{key}: required key is missing; allowed: a table with {', '.join(required)}"
                                + (f" (and {', '.join(optional)})" if optional else ""))
    return table


def _tables(name: str, tables) -> list:
    if tables is None:
        return []
    if not isinstance(tables, (list, tuple)):
        raise FlexbaseError(f"{name}: must be a list of [[{name}]] tables")
    return list(tables)


def read_disturbances(tables, k: int) -> tuple[Disturbance, ...]:
    """The ``[[disturbance]]`` tables (a list of dicts, or of :class:`Disturbance`) checked, for ``k`` base
    coordinates."""
    out = []
    for i, table in enumerate(_tables("disturbance", tables)):
        label = f"disturbance[{i}]"
        if isinstance(table, Disturbance):
            table = {"on": table.on, "force": table.force, "start": table.start, "duration": table.duration}
        t = _table(label, table, _DISTURBANCE_KEYS, _DISTURBANCE_KEYS)
        if t["on"] not in DISTURBANCE_ON:
            raise FlexbaseError(f"{label}.on: unknown {t['on']!r}; allowed: {', '.join(DISTURBANCE_ON)}")
        size = k if t["on"] == "base" else 3
        force = as_float_array(f"{label}.force", t["force"], size)
        start = scalar(f"{label}.start", t["start"])
        if start < 0:
            raise FlexbaseError(f"{label}.start: must be >= 0 s, got {start}")
        duration = float(check_finite_positive(f"{label}.duration", scalar(f"{label}.duration", t["duration"])))
        out.append(Disturbance(t["on"], force, start, duration))
    return tuple(out)


def read_payloads(tables) -> tuple[CarriedPayload, ...]:
    """The ``[[payload]]`` tables (a list of dicts, or of :class:`CarriedPayload`) checked."""
    out = []
    for i, table in enumerate(_tables("payload", tables)):
        label = f"payload[{i}]"
        if isinstance(table, CarriedPayload):
            table = payload_table(table)
        t = _table(label, table, _PAYLOAD_KEYS, ("mass", "com"))
        mass = float(check_finite_positive(f"{label}.mass", scalar(f"{label}.mass", t["mass"])))
        com = as_float_array(f"{label}.com", t["com"], 3)
        inertia = inertia_matrix(f"{label}.inertia", t.get("inertia", np.zeros(3)), definite=False)
        attach = scalar(f"{label}.attach", t.get("attach", 0.0))
        if attach < 0:
            raise FlexbaseError(f"{label}.attach: must be >= 0 s, got {attach}")
        release = t.get("release")
        if release is not None:
            release = scalar(f"{label}.release", release)
            if not release > attach:
                raise FlexbaseError(f"{label}.release: must be after attach = {attach:g} s, got {release}")
        known = t.get("known", True)
        if not isinstance(known, bool):
            raise FlexbaseError(f"{label}.known: must be true or false, got {known!r}")
        out.append(CarriedPayload(Payload(mass, com, inertia), attach, release, known))
    return tuple(out)


def disturbance_table(d: Disturbance) -> dict:
    """``d`` in the layout of its ``[[disturbance]]`` table."""
    return {"on": d.on, "force": d.force.tolist(), "start": d.start, "duration": d.duration}


def payload_table(p: CarriedPayload) -> dict:
    """``p`` in the layout of its ``[[payload]]`` table (``release`` left out when it is carried to the end)."""
    table = {"mass": p.body.mass, "com": np.asarray(p.body.com).tolist(),
             "inertia": np.asarray(p.body.inertia).tolist(), "attach": p.attach, "known": p.known}
    if p.release is not None:
        table["release"] = p.release
    return table


def sample_of(t: float, dt: float) -> int:
    """The control sample nearest time ``t`` [s] (step ``dt`` [s])."""
    return int(round(t / dt))


def check_times(disturbances, payloads, dt: float, t_total: float) -> None:
    """Raise a one-line error for a pulse shorter than one control step, or a pulse or payload after the run."""
    end = sample_of(t_total, dt)
    for i, d in enumerate(disturbances):
        if sample_of(d.start, dt) >= end:
            raise FlexbaseError(f"disturbance[{i}].start: {d.start:g} s is not before the run's end, "
                                f"path.duration + settle = {t_total:g} s")
        if sample_of(d.start + d.duration, dt) <= sample_of(d.start, dt):
            raise FlexbaseError(f"disturbance[{i}].duration: {d.duration:g} s is shorter than one control step "
                                f"({dt:g} s); allowed: at least one step")
    for i, p in enumerate(payloads):
        if sample_of(p.attach, dt) >= end:
            raise FlexbaseError(f"payload[{i}].attach: {p.attach:g} s is not before the run's end, "
                                f"path.duration + settle = {t_total:g} s")
        if p.release is not None and sample_of(p.release, dt) <= sample_of(p.attach, dt):
            raise FlexbaseError(f"payload[{i}].release: {p.release:g} s is within one control step of attach "
                                f"({dt:g} s); allowed: at least one step later")


def carried_at_start(payloads, dt: float) -> tuple[Payload, ...]:
    """The payload bodies carried at sample 0 (the plant's: known or not)."""
    return tuple(p.body for p in payloads if sample_of(p.attach, dt) == 0)


class Stretch(NamedTuple):
    """Samples from ``start`` on (to the next stretch's start) over which the loads do not change.

    Attributes
    ----------
    start : int
        The first control sample.
    plant : Loads
        What the plant carries.
    controller : tuple of Payload
        The payloads the controller's model carries (the known ones).
    """

    start: int
    plant: Loads
    controller: tuple


def schedule(disturbances, payloads, k: int, dt: float) -> tuple[Stretch, ...]:
    """The stretches of a run, the first at sample 0 (module docstring)."""
    on = lambda a, b, i: a <= i and (b is None or i < b)  # noqa: E731
    pulses = [(sample_of(d.start, dt), sample_of(d.start + d.duration, dt), d) for d in disturbances]
    carried = [(sample_of(p.attach, dt), None if p.release is None else sample_of(p.release, dt), p)
               for p in payloads]
    edges = sorted({0, *(e for a, b, _ in pulses + carried for e in (a, b) if e is not None)})
    out = []
    for i in edges:
        base, tip = np.zeros(k), np.zeros(3)
        for a, b, d in pulses:
            if on(a, b, i):
                if d.on == "base":
                    base += d.force
                else:
                    tip += d.force
        bodies = [p for a, b, p in carried if on(a, b, i)]
        out.append(Stretch(i, Loads(base, tip, tuple(p.body for p in bodies)),
                           tuple(p.body for p in bodies if p.known)))
    return tuple(out)
