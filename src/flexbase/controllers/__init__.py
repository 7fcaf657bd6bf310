"""The controllers: every :class:`~flexbase.controllers.base.ControlLaw` declared, by name (SPEC section 4).

The registry is built on first use from three sources, each declaration
checked as it is loaded (:func:`flexbase.controllers.base.check_law`):

1. the package's own: every module of this folder that defines ``CONTROLLER``
   (found by scanning the folder; the other modules are helpers), sorted by name;
2. entry points of the group :data:`ENTRY_POINTS` of installed packages, each
   naming a ``ControlLaw`` (``[project.entry-points."flexbase.controllers"]
   my-law = "my_package.my_law:CONTROLLER"``): what ``flexbase run`` and
   ``flexbase benchmark`` see without any code of the user's running first;
3. :func:`register_controller` calls, at the top level of a user's module.
   The local worker processes of a benchmark, sweep or robustness study
   import those modules again (:func:`registered_modules`); Dask workers
   see only the first two (install the package with an entry point there).
"""

from __future__ import annotations

import importlib
import importlib.metadata
import pkgutil
import re
import sys

import numpy as np

from ..errors import FlexbaseError
from ..structs import ControlParams
from ..values import choice
from .base import KINDS, SCENARIO_GAINS, ControlLaw, Gain

_NAME = re.compile(r"^[a-z0-9][a-z0-9-]*$")
_GAIN = re.compile(r"^[a-z][a-z0-9_]*$")

#: The entry-point group of controllers from other packages.
ENTRY_POINTS = "flexbase.controllers"


def _is_compiled(fn) -> bool:
    """A numba dispatcher (or, with numba's ``NUMBA_DISABLE_JIT``, the plain function that ``jit`` then returns)."""
    from numba.core import config
    from numba.core.dispatcher import Dispatcher

    return isinstance(fn, Dispatcher) or (config.DISABLE_JIT and callable(fn))


def check_law(law, where: str) -> ControlLaw:
    """Raise a one-line error naming ``where`` (the module or entry point) and the field unless ``law`` is a valid
    :class:`ControlLaw`; return it."""
    from .gain_rule import RULE_GAINS

    def bad(field: str, what: str):
        return FlexbaseError(f"controller {where}: {field}: {what}")

    if not isinstance(law, ControlLaw):
        raise bad("CONTROLLER", f"must be a flexbase.controllers.base.ControlLaw, got {type(law).__name__}")
    if not isinstance(law.name, str) or not _NAME.match(law.name):
        raise bad("name", f"must be lower case letters, digits and '-', got {law.name!r}")
    if not isinstance(law.description, str) or not law.description.strip() or "\n" in law.description:
        raise bad("description", "must be one non-empty line")
    for field in ("tracks_exactly", "respects_limits", "recommended", "switches_vs"):
        if not isinstance(getattr(law, field), bool):
            raise bad(field, f"must be true or false, got {getattr(law, field)!r}")
    if law.kind not in KINDS:
        raise bad("kind", f"unknown {law.kind!r}; allowed: {', '.join(KINDS)}")
    own, other = ("resolve", "torque") if law.kind == "acceleration" else ("torque", "resolve")
    if not _is_compiled(getattr(law, own)):
        raise bad(own, f"a controller of kind {law.kind!r} needs a numba-compiled {own} (flexbase._jit.jit), got "
                       f"{getattr(law, own)!r}")
    if getattr(law, other) is not None:
        raise bad(other, f"is of the other kind; a controller of kind {law.kind!r} has only {own}")
    for field in ("prepare", "reference", "report", "reset"):
        if getattr(law, field) is not None and not callable(getattr(law, field)):
            raise bad(field, f"must be callable, got {getattr(law, field)!r}")
    if not isinstance(law.gains, tuple):
        raise bad("gains", f"must be a tuple of Gain, got {type(law.gains).__name__}")
    seen = set()
    for i, g in enumerate(law.gains):
        field = f"gains[{i}]"
        if not isinstance(g, Gain):
            raise bad(field, f"must be a flexbase.controllers.base.Gain, got {type(g).__name__}")
        if not isinstance(g.name, str) or not _GAIN.match(g.name):
            raise bad(f"{field}.name", f"must be lower case letters, digits and '_', got {g.name!r}")
        if g.name in seen:
            raise bad(f"{field}.name", f"{g.name!r} is declared twice")
        if g.name in SCENARIO_GAINS:
            raise bad(f"{field}.name", f"{g.name!r} is a gain of every scenario; allowed: another name than "
                                       f"{', '.join(SCENARIO_GAINS)}")
        seen.add(g.name)
        for attr in ("unit", "description"):
            if not isinstance(getattr(g, attr), str) or not getattr(g, attr).strip():
                raise bad(f"{field}.{attr}", f"must be a non-empty string (gain {g.name!r})")
        if g.rule and g.default is not None or not g.rule and g.default is None:
            raise bad(f"{field}.default", f"gain {g.name!r} needs exactly one of a default and rule=True")
        if g.rule and g.name not in RULE_GAINS:
            raise bad(f"{field}.rule", f"the gain rule sets no {g.name!r}; it sets {', '.join(RULE_GAINS)}")
        if not g.rule and (isinstance(g.default, bool) or not isinstance(g.default, (int, float))
                           or not np.isfinite(g.default)):
            raise bad(f"{field}.default", f"must be a finite number, got {g.default!r}")
    return law


def check_gains(law: ControlLaw, gains: dict | None) -> None:
    """Raise a one-line error for a gain that ``law`` does not declare."""
    unknown = sorted(set(gains or {}) - {g.name for g in law.gains})
    if unknown:
        raise FlexbaseError(f"gains.{unknown[0]}: unknown key; allowed: {', '.join(SCENARIO_GAINS)}"
                            f"{''.join(', ' + g.name for g in law.gains)} (the gains of controller {law.name!r})")


def resolved_gains(law: ControlLaw, gains: dict | None = None, modes=None) -> dict[str, float]:
    """The value of each of ``law``'s own gains (name -> value, SI): the scenario's, else the default, else the rule's.

    Parameters
    ----------
    law : ControlLaw
    gains : dict, optional
        Values set by the scenario, by name.
    modes : BaseModes, optional
        The base modes at the start (:func:`flexbase.controllers.gain_rule.modes_at_start`); needed
        when a gain comes from the rule.

    Raises
    ------
    FlexbaseError
        For a gain the controller does not declare.
    """
    from .gain_rule import rule_gains

    check_gains(law, gains)
    gains = dict(gains or {})
    if any(g.rule and g.name not in gains for g in law.gains):
        if modes is None:
            raise ValueError("resolved_gains: a gain comes from the gain rule; pass the base modes")
        rule = rule_gains(modes)
        gains = {**{g.name: rule[g.name] for g in law.gains if g.rule}, **gains}
    return {g.name: float(gains.get(g.name, g.default)) for g in law.gains}


def control_params(law: ControlLaw, G_b: np.ndarray | None, b_b_threshold: float | None, vs_cutoff: float,
                   gains: dict | None = None, modes=None) -> ControlParams:
    """The :class:`~flexbase.structs.ControlParams` of ``law`` (what its compiled function receives by default).

    Parameters
    ----------
    law : ControlLaw
    G_b : ndarray, shape (k, k), or None
        Vibration-suppression gain [kg/s]; None: :func:`flexbase.controllers.gain_rule.g_b`.
    b_b_threshold : float or None
        The paper's rule: vibration suppression is off while ``|b_b| = 1/|det J_vs|`` exceeds it
        [1/(kg m^3) for paper-3r]; None: no such rule.
    vs_cutoff : float
        The scale-free rule (:func:`flexbase.controllers.nullspace.coupled_directions`; 0: none).
    gains : dict, optional
        Values of the controller's own gains by name; missing ones take their defaults or the rule's.
    modes : BaseModes, optional
        The base modes at the start; needed when a gain comes from the gain rule.
    """
    from . import gain_rule

    values = resolved_gains(law, gains, modes)
    if G_b is None:
        if modes is None:
            raise ValueError("control_params: G_b comes from the gain rule; pass the base modes")
        G_b = gain_rule.g_b(modes)
    threshold = np.inf if b_b_threshold is None else float(b_b_threshold)
    return ControlParams(np.ascontiguousarray(G_b, dtype=float), threshold, float(vs_cutoff),
                         np.array(list(values.values()), dtype=float))


_registry: dict[str, ControlLaw] = {}
_where: dict[str, str] = {}  # name -> where it was declared (for messages)
_registered: dict[str, str] = {}  # name -> module that called register_controller
_loaded = False


def _add(law, where: str) -> None:
    law = check_law(law, where)
    if law.name in _registry:
        if _registry[law.name] is law:
            return
        raise FlexbaseError(f"controller {where}: name: {law.name!r} is already the controller of {_where[law.name]}; "
                            "allowed: another name")
    if law.recommended:
        other = next((n for n, c in _registry.items() if c.recommended), None)
        if other is not None:
            raise FlexbaseError(f"controller {where}: recommended: {other!r} ({_where[other]}) is the recommended "
                                "controller already; allowed: false")
    _registry[law.name] = law
    _where[law.name] = where


def _load() -> dict[str, ControlLaw]:
    global _loaded
    if not _loaded:
        found = []
        for info in pkgutil.iter_modules(__path__):
            module = importlib.import_module(f"{__name__}.{info.name}")
            if hasattr(module, "CONTROLLER"):
                found.append((module.CONTROLLER, module.__name__))
        for ep in sorted(importlib.metadata.entry_points(group=ENTRY_POINTS), key=lambda e: e.name):
            where = f"entry point {ep.name} = {ep.value!r}"
            try:
                law = ep.load()
            except Exception as exc:  # the user's package: one line, not its traceback
                raise FlexbaseError(f"controller {where}: cannot be loaded: {type(exc).__name__}: {exc}") from None
            found.append((law, where))
        try:
            for law, where in sorted(found, key=lambda f: str(getattr(f[0], "name", ""))):
                _add(law, where)
        except FlexbaseError:
            _registry.clear()  # the next use says it again
            raise
        _loaded = True
    return _registry


def controllers() -> dict[str, ControlLaw]:
    """Every controller by name: the package's (sorted by name, with the entry points'), then the registered ones."""
    return dict(_load())


def get_controller(name: str) -> ControlLaw:
    """The controller called ``name``; a one-line error listing the names if there is none."""
    registry = _load()
    return registry[choice("controller", name, registry)]


def register_controller(law: ControlLaw) -> ControlLaw:
    """Add a user's controller to the registry (checked as the package's are); returns it.

    Call it at the top level of a module: the local worker processes of a
    benchmark, sweep or robustness study import that module again to see it.

    Raises
    ------
    FlexbaseError
        For a declaration that does not hold (naming the field), or a name already taken.
    """
    module = sys._getframe(1).f_globals.get("__name__", "__main__")
    _load()
    _add(law, f"{module} (register_controller)")
    _registered[law.name] = module
    return law


def registered_modules() -> tuple[str, ...]:
    """The modules that registered controllers (:func:`register_controller`), for worker processes to import."""
    return tuple(dict.fromkeys(m for m in _registered.values() if m not in ("__main__", "__mp_main__")))


def import_registered(modules) -> None:
    """Import ``modules`` (what :func:`registered_modules` returned in another process): their controllers register."""
    for module in modules:
        importlib.import_module(module)


__all__ = ["ENTRY_POINTS", "ControlLaw", "Gain", "check_gains", "check_law", "control_params", "controllers",
           "get_controller", "import_registered", "register_controller", "registered_modules", "resolved_gains"]
