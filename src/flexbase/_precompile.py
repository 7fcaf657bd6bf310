"""Compile ahead of first use what ``flexbase run`` of the shipped scenarios needs.

    python -m flexbase._precompile [SCENARIO ...]             # into the user's cache, for this CPU (make's set-up)
    python -m flexbase._precompile --portable DIR [SCENARIO ...]  # for the portable CPU target, into DIR (the wheel)

Each scenario (default: every shipped one) is run as ``flexbase run SCENARIO --no-plots`` in a process of its own,
two at a time, so that numba compiles and caches every function that run calls.  With ``--portable`` the processes
compile for numba's portable CPU target ``generic`` into a staging cache kept per version of the sources
(``~/.cache/flexbase/portable-<source hash>``: a second build of the same sources compiles nothing; the
staging caches of other sources are removed after a day unused), which is then
copied to DIR; :mod:`flexbase._cache` loads those entries wherever a native one is missing
(:data:`flexbase._cache.PORTABLE_DIR` is the installed package's ``_compiled`` folder).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from ._cache import _cache_dir, source_hash


def _run(name: str, env: dict) -> str | None:
    """``flexbase run name --no-plots`` in a fresh process; None, or what went wrong."""
    with tempfile.TemporaryDirectory() as out:
        done = subprocess.run([sys.executable, "-m", "flexbase.cli", "run", name, "--no-plots", "--out", out],
                              env=env, capture_output=True, text=True)
    return None if done.returncode == 0 else f"{name}: exit {done.returncode}: {done.stderr.strip()[-500:]}"


def precompile(names: list[str], portable: Path | None = None, workers: int = 2) -> list[str]:
    """Run ``names`` (shipped scenario names) to fill the compiled cache; return the failures (empty: all compiled).

    Parameters
    ----------
    names : list of str
    portable : Path, optional
        Compile for the portable CPU target and copy the entries to this folder (replacing it).
    workers : int
        Runs at once.
    """
    env = dict(os.environ)
    if portable is not None:
        base = Path(_cache_dir()).parent
        staging = base / f"portable-{source_hash()}"
        for old in base.glob("portable-*"):  # earlier versions of the sources, unused for a day
            if old != staging and time.time() - old.stat().st_mtime > 86400:
                shutil.rmtree(old, ignore_errors=True)
        env.update(NUMBA_CPU_NAME="generic", FLEXBASE_CACHE_DIR=str(staging))
        env.pop("NUMBA_CPU_FEATURES", None)
    with ThreadPoolExecutor(max(1, workers)) as pool:
        failures = [f for f in pool.map(lambda name: _run(name, env), names) if f]
    if portable is not None and not failures:
        shutil.rmtree(portable, ignore_errors=True)
        shutil.copytree(staging / "numba", portable, ignore=shutil.ignore_patterns("*.lock"))
    return failures


def main(argv=None) -> int:
    from .loop.scenario import builtin_scenarios

    parser = argparse.ArgumentParser(prog="python -m flexbase._precompile", description=__doc__.splitlines()[0])
    parser.add_argument("scenarios", nargs="*", help="shipped scenario names (default: all)")
    parser.add_argument("--portable", type=Path, help="compile for the portable CPU target into this folder")
    args = parser.parse_args(argv)
    names = args.scenarios or sorted(builtin_scenarios())
    failures = precompile(names, args.portable)
    for failure in failures:
        print(f"precompile: {failure}", file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
