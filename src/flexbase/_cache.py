"""Where flexbase's compiled code is stored, and when a stored entry may be used.

Numba checks a cached function against its own source file only, so a change
to a function it calls in another module (a controller, ``linalg``) would
leave a stale compiled caller in place.  flexbase therefore files every
compiled function of the package under a folder named by a hash of what its
compiled code can depend on (:func:`dependencies`): the import closure of its
module (module-level imports within the package, ``TYPE_CHECKING`` blocks
left out), and for a specialisation (:func:`flexbase._jit.specialize`) also the
dependencies of every function bound into it.  Editing a module recompiles the
functions whose closure holds it and nothing else: the analysis modules, the
CLI, the docs and the tests are in no compiled function's closure, nor is this
module (it decides where code is stored, never what the code is).  A
function's entries live under its place in the package, not its absolute
path, so every copy of the same sources (a checkout, an installed wheel, a
cluster's workers) shares one cache.

Where a native entry is missing, the portable one shipped with a wheel is
loaded instead (:data:`PORTABLE_DIR`, :mod:`flexbase._precompile`).
Importing this module installs all of it into numba (done by :mod:`flexbase._jit`).
"""

from __future__ import annotations

import ast
import fcntl
import hashlib
import inspect
import os
import tempfile
import time
from functools import cache
from pathlib import Path

import numba.core.config
from numba.core import caching, event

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
    return frozenset(found - {path, Path(__file__).resolve()})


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

    The import closure of its module and :mod:`flexbase._jit` (numba's options); for a
    :func:`flexbase._jit.specialize` result, also the dependencies of every function bound into it.  This
    module is in none: it decides where code is stored, not what it is.
    """
    fn = getattr(fn, "py_func", fn)
    bound = getattr(fn, "_flexbase_dependencies", None)
    if bound is not None:
        return bound
    try:
        path = Path(inspect.getfile(fn)).resolve()
    except TypeError:  # a builtin: nothing of ours
        return frozenset()
    return _closure(path) | {_ROOT / "_jit.py"}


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


#: The compiled code shipped with a wheel (``python -m flexbase._precompile --portable``), for the portable CPU
#: target ``generic``: what a function whose native cache entry is missing loads instead of compiling.
PORTABLE_DIR = _ROOT / "_compiled"
_GENERIC = ("generic", "")


def _with_portable_fallback(load):
    """numba's ``Cache._load_overload``, falling back on :data:`PORTABLE_DIR`'s entry when the native one is missing.

    The portable entries were compiled for the CPU name ``generic`` (numba's portable target: the baseline
    instruction set of the architecture, no host features), which any CPU of the architecture runs; numba files
    them under that CPU name, so the fallback asks for the same signature and code under it.
    """

    def load_overload(self, sig, target_context):
        data = load(self, sig, target_context)
        locator = self._impl.locator
        if data is not None or not isinstance(locator, _PackageCacheLocator) or not PORTABLE_DIR.is_dir():
            return data
        portable = caching.IndexDataCacheFile(
            cache_path=locator.get_cache_path().replace(numba.core.config.CACHE_DIR, str(PORTABLE_DIR), 1),
            filename_base=self._impl.filename_base, source_stamp=locator.get_source_stamp())
        sig_key, (triple, *_), code = self._index_key(sig, target_context.codegen())
        data = portable.load((sig_key, (triple, *_GENERIC), code))
        return None if data is None else self._impl.rebuild(target_context, data)

    return load_overload


caching.IndexDataCacheFile.save = _locked(caching.IndexDataCacheFile.save)
caching.Cache._load_overload = _with_portable_fallback(caching.Cache._load_overload)

if not os.environ.get("NUMBA_CACHE_DIR"):  # a user's own choice wins
    numba.core.config.CACHE_DIR = _cache_dir()
    caching.CacheImpl._locator_classes.insert(0, _PackageCacheLocator)


class CompileClock(event.Listener):
    """Seconds numba spends compiling (or loading compiled code) while installed: ``with CompileClock() as clock``.

    ``clock.seconds`` sums the outermost ``numba:compile`` events (a compile nested in another is inside it).
    """

    def __init__(self):
        self.seconds = 0.0
        self._depth = 0
        self._start = 0.0

    def on_start(self, ev):
        if self._depth == 0:
            self._start = time.perf_counter()
        self._depth += 1

    def on_end(self, ev):
        self._depth -= 1
        if self._depth == 0:
            self.seconds += time.perf_counter() - self._start

    def __enter__(self):
        event.register("numba:compile", self)
        return self

    def __exit__(self, *exc):
        event.unregister("numba:compile", self)
        return False
