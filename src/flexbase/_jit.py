"""One body, many compiled specialisations: how flexbase keeps Python out of the inner step.

The simulation loop, the control law and RK4 are each written once, as plain
functions whose collaborators (the forward dynamics, the controller, the
plant) are free global names.  :func:`specialize` binds those names and
returns either the Python function (for plants that are Python, e.g. MuJoCo
or Pinocchio) or a numba-compiled one.  Numba cannot cache functions that
take compiled functions as arguments or in closures (their pickled identity
changes per process), but it caches functions that call module globals; each
specialisation gets its own qualified name, hence its own on-disk cache entry.

Numba keys a cached function by its own source file only, so a change to a
function it calls in another module (a controller, ``linalg``) would leave a
stale compiled caller in place.  Importing this module therefore points
numba's cache at a folder named by a hash of every source file of the
package: any change to flexbase's code starts a fresh cache.  Inside that
folder a file's entries are named by its place in the package, not by its
absolute path, so every copy of the same sources (a checkout, an installed
wheel, a cluster's workers) shares one compiled cache.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import re
import tempfile
import types
from functools import cache
from pathlib import Path

import numba.core.config
from numba import njit
from numba.core import caching

_ROOT = Path(__file__).resolve().parent


@cache
def source_hash() -> str:
    """16 hex digits of a hash of every source file of the package (as this process first read them)."""
    root = _ROOT
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _cache_dir() -> str:
    """``$FLEXBASE_CACHE_DIR`` (default ``~/.cache/flexbase``) / ``numba-<hash of the package's sources>``."""
    base = os.environ.get("FLEXBASE_CACHE_DIR") or os.path.join(os.path.expanduser("~"), ".cache", "flexbase")
    path = os.path.join(base, "numba-" + source_hash())
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:  # no writable home: a per-user temporary folder still caches within the machine
        path = os.path.join(tempfile.gettempdir(), f"flexbase-{os.getuid()}", "numba-" + source_hash())
        os.makedirs(path, exist_ok=True)
    return path


class _PackageCacheLocator(caching.UserProvidedCacheLocator):
    """numba's locator for ``CACHE_DIR``, with a flexbase file's entries under its package-relative folder."""

    @classmethod
    def get_suitable_cache_subpath(cls, py_file):
        return "_".join(("flexbase",) + Path(py_file).resolve().parent.relative_to(_ROOT).parts)

    @classmethod
    def from_function(cls, py_func, py_file):
        return super().from_function(py_func, py_file) if Path(py_file).resolve().is_relative_to(_ROOT) else None


def _locked(save):
    """numba's ``IndexDataCacheFile.save`` under an exclusive lock on ``<index file>.lock``.

    numba saves a cache entry as: read the index, add the entry (a new data file name, the first free one),
    write the index, write the data.  Two processes compiling two signatures of one function at once (parallel
    tests, a sweep's workers, after a source edit) could both take the same data file name, leaving the index
    pointing at the other's code; under the lock one save sees the other's entry.
    """

    def locked_save(self, key, data):
        try:
            lock = open(self._index_path + ".lock", "a")
        except OSError:  # an unwritable cache folder: numba's own handling of the save applies
            return save(self, key, data)
        with lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            return save(self, key, data)

    return locked_save


caching.IndexDataCacheFile.save = _locked(caching.IndexDataCacheFile.save)

if not os.environ.get("NUMBA_CACHE_DIR"):  # a user's own choice wins
    numba.core.config.CACHE_DIR = _cache_dir()
    caching.CacheImpl._locator_classes.insert(0, _PackageCacheLocator)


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
    return jit(fn) if compiled else fn


def jit(fn=None, **options):
    """numba's ``njit`` with flexbase's options: cached on disk and numpy's error model (see :func:`specialize`);
    ``options`` (e.g. ``inline="always"``) are added.  Use as ``@jit`` or ``@jit(inline="always")``."""
    options = {"cache": True, "error_model": "numpy", **options}
    return njit(**options) if fn is None else njit(**options)(fn)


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
