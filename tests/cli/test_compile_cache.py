"""The compiled cache is keyed by what the compiled code depends on (flexbase._cache.dependencies).

Editing a module that no compiled function imports (the analysis, the CLI, the result writers, the scenario
reader) must recompile nothing; editing a controller must recompile that controller and the loops bound to it,
and nothing of the dynamics.  Checked on a copy of the package run in a subprocess, from numba's own account of
its cache (``NUMBA_DEBUG_CACHE``: a line per entry loaded or saved).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

from conftest import ROOT

from flexbase._cache import dependencies
from flexbase.loop.kernels import make_loop
from flexbase.loop.scenario import load_scenario
from flexbase.loop.setup import setup_run
from flexbase.plants import make_plant

SRC = ROOT / "src" / "flexbase"
RUN = """
import flexbase
s = flexbase.load_scenario("paper-fast").replace(duration=0.2, settle=0.0)
print("status", flexbase.simulate(s).status)
"""


def _loop_of(name):
    scenario = load_scenario(name)
    plant = make_plant("pinocchio", scenario.robot, scenario.dt, 1)
    return make_loop(setup_run(scenario).step, plant.step, True)


def test_a_loop_depends_on_its_model_controller_and_plant_and_on_no_python_module():
    files = {p.relative_to(SRC).as_posix() for p in dependencies(_loop_of("paper-slow"))}
    assert {"loop/kernels.py", "controllers/pinv_vs.py", "dynamics/planar.py", "plants/rk4.py",
            "dynamics/linalg.py", "structs.py", "_jit.py", "controllers/trajectory.py"} <= files
    python_only = {"cli.py", "loop/simulate.py", "loop/scenario.py", "loop/controller.py", "loop/setup.py",
                   "loop/paths.py", "loop/log.py", "controllers/__init__.py", "controllers/pinv.py",
                   "dynamics/chain.py", "robots/schema.py", "robots/urdf_xml.py", "robots/build.py", "errors.py",
                   "__init__.py"}
    assert not files & python_only, files & python_only
    assert not [f for f in files if f.startswith(("analysis/", "results/"))]


def _run(tree: Path) -> list[str]:
    """The numba cache lines of one short paper-fast run of the package copy in ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree), "NUMBA_DEBUG_CACHE": "1"}
    env.pop("NUMBA_CACHE_DIR", None)
    done = subprocess.run([sys.executable, "-c", RUN], env=env, capture_output=True, text=True, timeout=900,
                          cwd=tree)
    assert done.returncode == 0 and "status ok" in done.stdout, done.stderr[-2000:]
    return [line for line in done.stdout.splitlines() if line.startswith("[cache] ")]


def _entries(lines: list[str]) -> dict[str, tuple[str, str]]:
    """Function (data file name without its Python version and number) -> (its cache folder, loaded or saved)."""
    found = {}
    for line in lines:
        match = re.match(r"\[cache\] data (loaded from|saved to) '([^']+)'", line)
        if match:
            path = Path(match[2])
            found[re.sub(r"-\d+\.py\d+\.\d+\.nbc$", "", path.name)] = (path.parent.as_posix(), match[1].split()[0])
    return found


def test_editing_python_modules_recompiles_nothing_and_a_controller_only_its_own(tmp_path):
    tree = tmp_path / "src"
    shutil.copytree(SRC, tree / "flexbase", ignore=shutil.ignore_patterns("__pycache__"))
    before = _entries(_run(tree))  # the copy shares the user's cache (the same package-relative files)
    for edited in ("cli.py", "analysis/identify/fit.py", "loop/metrics.py", "loop/simulate.py", "loop/scenario.py"):
        with open(tree / "flexbase" / edited, "a") as f:
            f.write("\n# an edit that changes no compiled code\n")
    after = _entries(_run(tree))  # a warm run lists what Python calls: the loop, the terms for the start
    assert any(name.startswith("kernels._loop") for name in after)
    assert all(how == "loaded" and before.get(name, (folder,))[0] == folder for name, (folder, how) in after.items())
    with open(tree / "flexbase" / "controllers" / "pinv_vs.py", "a") as f:
        f.write("\n# an edit of the paper's controller (test_compile_cache)\n")
    edited = _entries(_run(tree))  # its content is fixed: compiled by the first run of this test, loaded after
    bound = ("pinv_vs.resolve", "kernels._control_step", "kernels._loop")
    assert all(edited[name][0] != after[name][0] for name in after if name.startswith(bound))
    assert all(edited[name] == (after[name][0], "loaded") for name in after if not name.startswith(bound))
    assert all(name.startswith(bound) for name, (_, how) in edited.items() if how == "saved")
