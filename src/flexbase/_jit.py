"""One body, many compiled specialisations: how flexbase keeps Python out of the inner step.

The simulation loop, the control law and RK4 are each written once, as plain
functions whose collaborators (the forward dynamics, the controller, the
plant) are free global names.  :func:`specialize` binds those names and
returns either the Python function (for plants that are Python, e.g. MuJoCo
or Pinocchio) or a numba-compiled one.  Numba cannot cache functions that
take compiled functions as arguments or in closures (their pickled identity
changes per process), but it caches functions that call module globals; each
specialisation gets its own qualified name, hence its own on-disk cache entry.
"""

from __future__ import annotations

import re
import types
from functools import cache

from numba import njit


def _label(fn) -> str:
    name = getattr(fn, "__module__", "") + "." + getattr(fn, "__qualname__", getattr(fn, "__name__", "fn"))
    return re.sub(r"\W", "_", name.removeprefix("flexbase."))


@cache
def _specialize(template, compiled: bool, bindings: tuple):
    scope = dict(template.__globals__)
    scope.update(bindings)
    fn = types.FunctionType(template.__code__, scope, template.__name__, template.__defaults__, template.__closure__)
    fn.__qualname__ = template.__qualname__ + "__" + "__".join(_label(v) for _, v in bindings)
    fn.__module__ = template.__module__
    fn.__doc__ = template.__doc__
    return njit(cache=True)(fn) if compiled else fn


def specialize(template, compiled: bool, **bindings):
    """``template`` with its free global names bound to ``bindings``.

    Parameters
    ----------
    template : function
        A module-level function that calls the bound names as globals.
    compiled : bool
        Return a numba-compiled (and disk-cached) function; otherwise Python.
    **bindings
        Name -> function; compiled functions when ``compiled`` is true.
    """
    return _specialize(template, compiled, tuple(sorted(bindings.items())))
