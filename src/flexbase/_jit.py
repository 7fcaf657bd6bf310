"""One body, many compiled specialisations: how flexbase keeps Python out of the inner step.

The simulation loop, the control law and RK4 are each written once, as plain
functions whose collaborators (the forward dynamics, the controller, the
plant) are free global names.  :func:`specialize` binds those names and
returns either the Python function (for plants that are Python, e.g. MuJoCo
or Pinocchio) or a numba-compiled one.  Numba cannot cache functions that
take compiled functions as arguments or in closures (their pickled identity
changes per process), but it caches functions that call module globals; each
specialisation gets its own qualified name, hence its own on-disk cache entry,
filed by what it depends on (:mod:`flexbase._cache`).
"""

from __future__ import annotations

import hashlib
import re
import types
from functools import cache

from numba import njit

from ._cache import dependencies, source_hash  # noqa: F401 (source_hash: what result records say of the code)


def _label(fn) -> str:
    name = getattr(fn, "__module__", "") + "." + getattr(fn, "__qualname__", getattr(fn, "__name__", "fn"))
    return re.sub(r"\W", "_", name.removeprefix("flexbase."))


@cache
def _specialize(template, compiled: bool, bindings: tuple):
    scope = dict(template.__globals__)
    scope.update(bindings)
    fn = types.FunctionType(template.__code__, scope, template.__name__, template.__defaults__, template.__closure__)
    labels = "__".join(_label(v) for _, v in bindings)  # unique per binding; hashed to keep cache file names short
    fn.__qualname__ = template.__qualname__ + "__" + hashlib.sha256(labels.encode()).hexdigest()[:16]
    fn.__module__ = template.__module__
    fn.__doc__ = template.__doc__
    fn._flexbase_dependencies = frozenset().union(dependencies(template), *(dependencies(v) for _, v in bindings))
    return jit(fn) if compiled else fn


def jit(fn=None, **options):
    """numba's ``njit`` with flexbase's options: cached on disk and numpy's error model (see :func:`specialize`);
    ``options`` (e.g. ``inline="always"``) are added.  Use as ``@jit`` or ``@jit(inline="always")``."""
    options = {"cache": True, "error_model": "numpy", **options}
    return njit(**options) if fn is None else njit(**options)(fn)


def unbound(*args):
    """What a template's collaborator names stand for until :func:`specialize` binds them (a module binds
    ``name = unbound`` at its top, so a reader finds the name and the binder beside it)."""
    raise NotImplementedError("a compiled template's collaborator was called before specialize bound it")


def specialize(template, compiled: bool, **bindings):
    """``template`` with its free global names bound to ``bindings``.

    Parameters
    ----------
    template : function
        A module-level function that calls the bound names as globals.
    compiled : bool
        Return a numba-compiled (and disk-cached) function; otherwise Python.  Compiled with numpy's error
        model: a float division by zero gives inf or NaN (which the loop reports as divergence) instead of
        raising; without the raise paths numba can prune the reference counts of the per-step functions'
        arrays (``benchmarks/refcounts.py``).
    **bindings
        Name -> function; compiled functions when ``compiled`` is true.
    """
    return _specialize(template, compiled, tuple(sorted(bindings.items())))
