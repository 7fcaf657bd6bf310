"""One body, many compiled specialisations: how flexbase keeps Python out of the inner step.

The simulation loop, the control law and RK4 are each written once, as plain
functions whose collaborators (the forward dynamics, the controller, the
plant) are free global names.  :func:`specialize` binds those names and
returns either the Python function (for plants that are Python, e.g. MuJoCo
or Pinocchio) or a numba-compiled one.  Numba cannot cache functions that
take compiled functions as arguments or in closures (their pickled identity
changes per process), but it caches functions that call module globals; each
specialisation gets its own qualified name, hence its own on-disk cache entry.

Numba checks a cached function against its own source file only, so a change
to a function it calls in another module (a controller, ``linalg``) would
leave a stale compiled caller in place.  flexbase therefore files every
compiled function of the package under a folder named by a hash of what its
compiled code can depend on (:func:`dependencies`): the import closure of its
module (module-level imports within the package, ``TYPE_CHECKING`` blocks
left out), and for a specialisation also the dependencies of every function
bound into it.  Editing a module recompiles the functions whose closure holds
it and nothing else: the analysis modules, the CLI, the docs and the tests
are in no compiled function's closure.  A function's entries live under its
place in the package, not its absolute path, so every copy of the same
sources (a checkout, an installed wheel, a cluster's workers) shares one cache.
"""

from __future__ import annotations

import ast
import fcntl
import hashlib
import inspect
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
    """16 hex digits of a hash of every source file of the package (as this process first read them).

    What a stored result record says of the code that made it (:mod:`flexbase.analysis.sweep`); the compiled
    cache is keyed more finely, by :func:`dependencies`.
    """
    return _digest(tuple(sorted(_ROOT.rglob("*.py"))))


@cache
def _digest(files: tuple[Path, ...]) -> str:
    """16 hex digits of a hash of ``files``' names (package-relative where they are in it) and contents."""
    digest = hashlib.sha256()
    for path in files:
        digest.update((path.relative_to(_ROOT).as_posix() if path.is_relative_to(_ROOT) else str(path)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _module_file(name: str) -> Path | None:
    """The source file of the package module ``name`` (dotted, below ``flexbase``), or None."""
    path = _ROOT.joinpath(*name.split(".")) if name else _ROOT
    if path.with_suffix(".py").is_file():
        return path.with_suffix(".py")
    return path / "__init__.py" if (path / "__init__.py").is_file() else None


def _top_level(body):
    """The statements run on import: ``body`` and the blocks of its if/try/with, without ``if TYPE_CHECKING``."""
    for node in body:
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            yield from _top_level(node.orelse)
        elif isinstance(node, (ast.If, ast.Try, ast.With)):
            for block in ("body", "orelse", "finalbody"):
                yield from _top_level(getattr(node, block, []))
            for handler in getattr(node, "handlers", []):
                yield from _top_level(handler.body)
        else:
            yield node


@cache
def _imports(path: Path) -> frozenset[Path]:
    """The package's source files that module ``path`` imports when it is imported (module-level imports)."""
    if not path.is_relative_to(_ROOT):
        return frozenset()
    package = path.parent.relative_to(_ROOT).parts
    found = set()
    for node in _top_level(ast.parse(path.read_bytes()).body):
        if isinstance(node, ast.Import):
            names = [a.name.removeprefix("flexbase.") for a in node.names if a.name.startswith("flexbase.")]
        elif isinstance(node, ast.ImportFrom) and (node.level or (node.module or "").split(".")[0] == "flexbase"):
            base = package[: len(package) - node.level + 1] if node.level else ()
            module = ".".join(base + tuple((node.module or "").split(".")[1 if not node.level else 0 :]))
            module = module.strip(".")
            names = [module] + [f"{module}.{a.name}".strip(".") for a in node.names]  # a name may be a submodule
        else:
            continue
        found.update(f for f in map(_module_file, names) if f is not None)
    return frozenset(found - {path})


@cache
def _closure(path: Path) -> frozenset[Path]:
    """``path`` and every package source file its import reaches."""
    seen, todo = set(), [path]
    while todo:
        p = todo.pop()
        if p not in seen:
            seen.add(p)
            todo.extend(_imports(p))
    return frozenset(seen)


def dependencies(fn) -> frozenset[Path]:
    """The source files the compiled code of ``fn`` (a function or a numba dispatcher) can depend on.

    The import closure of its module and this module; for a :func:`specialize` result, also the dependencies
    of every function bound into it.
    """
    fn = getattr(fn, "py_func", fn)
    bound = getattr(fn, "_flexbase_dependencies", None)
    if bound is not None:
        return bound
    try:
        path = Path(inspect.getfile(fn)).resolve()
    except TypeError:  # a builtin: nothing of ours
        return frozenset()
    return _closure(path) | {Path(__file__).resolve()}


def _cache_dir() -> str:
    """``$FLEXBASE_CACHE_DIR`` (default ``~/.cache/flexbase``) / ``numba``."""
    base = os.environ.get("FLEXBASE_CACHE_DIR") or os.path.join(os.path.expanduser("~"), ".cache", "flexbase")
    path = os.path.join(base, "numba")
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:  # no writable home: a per-user temporary folder still caches within the machine
        path = os.path.join(tempfile.gettempdir(), f"flexbase-{os.getuid()}", "numba")
        os.makedirs(path, exist_ok=True)
    return path


class _PackageCacheLocator(caching.UserProvidedCacheLocator):
    """numba's locator for ``CACHE_DIR``: a package function's entries under its package-relative folder and the
    hash of its :func:`dependencies`, so that no two versions of its dependencies share an entry."""

    def __init__(self, py_func, py_file):
        super().__init__(py_func, py_file)
        self._cache_path = os.path.join(self._cache_path, _digest(tuple(sorted(dependencies(py_func)))))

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
