"""The package as a user installs it: the lock agrees with pyproject.toml, and the built wheel runs on its own.

The wheel test builds the wheel, installs it into a fresh venv outside the repository and runs the
``flexbase`` command from there: ``flexbase list`` and ``flexbase run paper-fast`` (the paper's Fig. 3
run), not the whole ``flexbase reproduce``, which runs ten closed loops (about 16 s even with every
controller compiled) and needs nothing of the package that one run does not: the installed code, a
shipped scenario and the compiled loop.  The wheel test checks every shipped data file is in the wheel.
To stay fast and offline, the fresh venv reuses this environment's dependencies through a ``.pth``
file, and the wheel goes in with ``--no-deps`` (by the lock's uv, which, unlike pip, sees only the fresh venv's
own packages, not the ones the ``.pth`` file adds): what is tested is the wheel's own contents.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import site
import subprocess
import sys
import zipfile
from importlib import metadata
from pathlib import Path

import pytest
from conftest import ROOT
from packaging.markers import Marker
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from uv import find_uv_bin

from flexbase.files import tomllib

SRC = ROOT / "src" / "flexbase"


def _lock_pins() -> dict[str, str]:
    """requirements.lock's pins that apply to this interpreter: canonical name -> version."""
    pins = {}
    for line in (ROOT / "requirements.lock").read_text().splitlines():
        match = re.match(r"^([A-Za-z0-9._-]+)==([^ ;\\]+)\s*(?:;\s*([^\\]+?))?\s*\\?$", line)
        if match and (match[3] is None or Marker(match[3]).evaluate()):
            name = canonicalize_name(match[1])
            assert name not in pins, f"requirements.lock pins {name} twice for this Python"
            pins[name] = match[2]
    return pins


def _declared() -> list[Requirement]:
    """Every requirement of pyproject.toml: dependencies and all extras."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    texts = project["dependencies"] + [r for extra in project["optional-dependencies"].values() for r in extra]
    return [Requirement(t) for t in texts]


def test_lock_pins_every_declared_requirement_within_its_range():
    pins = _lock_pins()
    for req in _declared():
        if req.marker is not None and not req.marker.evaluate():
            continue
        name = canonicalize_name(req.name)
        assert name in pins, f"{req.name} is in pyproject.toml but not in requirements.lock: run make lock"
        assert req.specifier.contains(pins[name], prereleases=True), \
            f"requirements.lock pins {name}=={pins[name]}, outside pyproject.toml's {req}: run make lock"


def test_environment_is_the_lock():
    """make installs the lock: every locked package is installed at exactly its locked version."""
    wrong = {}
    for name, version in _lock_pins().items():
        try:
            installed = metadata.version(name)
        except metadata.PackageNotFoundError:
            installed = None
        if installed != version:
            wrong[name] = (version, installed)
    assert not wrong, f"locked (version, installed) differ: {wrong}; run make (the .venv is older than the lock)"


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel of this source tree, built without network (setuptools comes from the lock)."""
    out = tmp_path_factory.mktemp("dist")
    tree = out / "tree"  # setuptools builds in the source folder (build/, *.egg-info): a copy keeps the repo clean
    (tree / "src").mkdir(parents=True)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, tree)
    shutil.copytree(ROOT / "tools", tree / "tools", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(SRC, tree / "src" / "flexbase",
                    ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc", "_compiled"))
    # the portable compiled code of the one scenario the tests below run (a release wheel holds every shipped one)
    env = {**os.environ, "FLEXBASE_PRECOMPILE_SCENARIOS": "paper-fast"}
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation",
                    "--wheel-dir", str(out), str(tree)], check=True, cwd=out, env=env)
    (path,) = out.glob("flexbase-*.whl")
    return path


def test_wheel_holds_every_source_and_data_file(wheel):
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
    expected = {"flexbase/" + p.relative_to(SRC).as_posix() for p in SRC.rglob("*")
                if p.is_file() and not {"__pycache__", "_compiled"} & set(p.parts)
                and p.suffix not in (".pyc", ".nbi", ".nbc")}
    assert expected - names == set()
    assert any(n.startswith("flexbase/_compiled/flexbase_loop/") and n.endswith(".nbc") for n in names)
    assert any(n.endswith(".dist-info/entry_points.txt") for n in names)


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory) -> dict:
    """A fresh venv outside the repository with the wheel installed: its ``flexbase`` command and environment."""
    home = tmp_path_factory.mktemp("user")
    venv = home / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    where = [str(venv / "bin" / "python"), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"]
    purelib = Path(subprocess.run(where, check=True, capture_output=True, text=True).stdout.strip())
    # The dependencies: this environment's site-packages, with their own .pth files (cmeel's for Pinocchio).
    (purelib / "_flexbase_test_deps.pth").write_text("".join(f"import site; site.addsitedir({d!r})\n"
                                                             for d in site.getsitepackages()))
    subprocess.run([find_uv_bin(), "pip", "install", "--quiet", "--offline", "--python", str(venv / "bin" / "python"),
                    "--no-deps", str(wheel)], check=True)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return {"bin": venv / "bin", "purelib": purelib, "cwd": home, "env": env}


def _flexbase(installed, *args, env=None) -> subprocess.CompletedProcess:
    return subprocess.run([str(installed["bin"] / "flexbase"), *args], cwd=installed["cwd"],
                          env={**installed["env"], **(env or {})}, capture_output=True, text=True, timeout=600)


def test_installed_wheel_is_what_runs(installed):
    where = subprocess.run([str(installed["bin"] / "python"), "-c", "import flexbase; print(flexbase.__file__)"],
                           cwd=installed["cwd"], env=installed["env"], check=True, capture_output=True, text=True)
    assert Path(where.stdout.strip()).is_relative_to(installed["purelib"])
    assert not Path(where.stdout.strip()).is_relative_to(ROOT)


def test_installed_list_shows_the_shipped_files(installed):
    done = _flexbase(installed, "list", "--json")
    assert done.returncode == 0, done.stderr
    listed = json.loads(done.stdout)
    assert {s["name"] for s in listed["scenarios"]} == {p.stem for p in (SRC / "data" / "scenarios").glob("*.toml")}


def test_installed_run_matches_the_source_tree_and_compiles_nothing(installed, tmp_path):
    """paper-fast run by the installed command, with an empty cache: the metrics of the same run from this tree,
    and nothing compiled: every compiled function comes from the wheel's portable code (flexbase._cache)."""
    from flexbase import load_scenario, simulate

    reference = simulate(load_scenario("paper-fast")).summary()
    # numba prints each cache file it loads or saves ("[cache] data loaded from '...'"): the run's own account
    env = {"NUMBA_DEBUG_CACHE": "1", "FLEXBASE_CACHE_DIR": str(tmp_path / "empty-cache")}
    done = _flexbase(installed, "run", "paper-fast", "--out", "run", env=env)
    assert done.returncode == 0, done.stderr
    run = installed["cwd"] / "run"
    assert {p.name for p in run.iterdir()} >= {"timeseries.csv", "summary.json", "figure.png"}
    summary = json.loads((run / "summary.json").read_text())
    assert summary["completed"] is True
    for key in ("t_end", "peak_base_deflection_m", "residual_base_deflection_m", "max_tip_error_m"):
        assert summary[key] == pytest.approx(reference[key], rel=1e-9, abs=1e-15), key
    cache = [line for line in done.stdout.splitlines() if line.startswith("[cache] ")]
    loaded = [line for line in cache if line.startswith("[cache] data loaded from ")]
    shipped = f"[cache] data loaded from '{installed['purelib'] / 'flexbase' / '_compiled'}{os.sep}"
    assert loaded and all(line.startswith(shipped) for line in loaded), cache
    assert not [line for line in cache if " saved to " in line], cache
