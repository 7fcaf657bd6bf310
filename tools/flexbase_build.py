"""flexbase's build backend: setuptools', with the portable compiled code put into the wheel.

``build_wheel`` first runs ``python -m flexbase._precompile --portable src/flexbase/_compiled`` on the tree being
built, so that the wheel's first ``flexbase run`` of a shipped scenario loads compiled code instead of compiling
it (:mod:`flexbase._cache`).  That needs flexbase's dependencies in the building environment: ``make wheel`` (or
``pip wheel --no-build-isolation``) builds in the project's .venv; an isolated build, or ``FLEXBASE_PRECOMPILE=0``,
makes a wheel without it (it then compiles on first use, as a source checkout does).  Editable installs and
source distributions are setuptools' own.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from setuptools import build_meta as _setuptools
from setuptools.build_meta import *  # noqa: F403 (the rest of the backend interface, unchanged)


def build_wheel(wheel_directory, config_settings=None, metadata_directory=None):
    src = Path.cwd() / "src"
    if os.environ.get("FLEXBASE_PRECOMPILE", "1") != "0":
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(src), os.environ.get("PYTHONPATH", "")])}
        probe = subprocess.run([sys.executable, "-c", "import numba, pinocchio, mujoco"], env=env, capture_output=True)
        if probe.returncode:
            print("flexbase build: no numba/pinocchio here (an isolated build): the wheel compiles on first use",
                  file=sys.stderr)
        else:
            names = os.environ.get("FLEXBASE_PRECOMPILE_SCENARIOS", "").split()
            into = src / "flexbase" / "_compiled"
            subprocess.run([sys.executable, "-m", "flexbase._precompile", "--portable", str(into), *names],
                           env=env, check=True)
    return _setuptools.build_wheel(wheel_directory, config_settings, metadata_directory)
