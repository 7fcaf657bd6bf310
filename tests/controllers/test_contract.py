"""The controller contract: declarations checked when loaded, and a user's own controller run without forking.

A damped least-squares law (``test-dls``) is declared and registered at the top of this module, as a user's
module would; a torque-kind law (``test-replay``) replays a run's torques through the loop's second kind.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest
from conftest import short_scenario

import flexbase
from flexbase import cli
from flexbase._jit import jit
from flexbase.controllers import check_law, controllers, get_controller
from flexbase.controllers.base import gain_index
from flexbase.dynamics.linalg import det_jvs
from flexbase.errors import FlexbaseError
from flexbase.loop.scenario import load_scenario
from flexbase.structs import ControlOutput, TorqueOutput

DLS_GAINS = (flexbase.Gain("damping", "m", "lambda of the damped least squares", default=0.05),)
DAMPING = gain_index(DLS_GAINS, "damping")


@jit
def dls_resolve(inp, p):
    """ddq = J^T (J J^T + lambda^2 I)^-1 w: bounded everywhere, not exact (J L = J J^T (J J^T + lambda^2 I)^-1)."""
    J = inp.J
    lam = p.gains[DAMPING]
    L = J.T @ np.linalg.inv(J @ J.T + lam * lam * np.eye(J.shape[0]))
    return ControlOutput(L, np.zeros(J.shape[1]), det_jvs(J, inp.H_bm), 0.0, False)


DLS = flexbase.register_controller(flexbase.ControlLaw(
    name="test-dls", description="damped least-squares tip tracking (a test's own law)", resolve=dls_resolve,
    gains=DLS_GAINS, tracks_exactly=False, respects_limits=False,
))


class ReplayParams(NamedTuple):
    """What ``test-replay`` applies: tau*(t_i) (N, n) [N m] and x*(t_i) (N, 2 nv), feedback K (n, 2 nv), dt [s]."""

    tau: np.ndarray
    x: np.ndarray
    K: np.ndarray
    dt: float


@jit
def replay_torque(inp, p):
    """tau = tau*(t) + K (x*(t) - x): the form of issue 20's optimal controller."""
    i = min(int(round(inp.t / p.dt)), p.tau.shape[0] - 1)
    return TorqueOutput(p.tau[i] + p.K @ (p.x[i] - inp.x), True)


_REPLAYED = {}  # the run test-replay replays: "tau", "x", "K"


def _replay_prepare(run):
    """The per-run hook: the replayed run's arrays (checked against the run's sizes)."""
    assert run.x0.shape == _REPLAYED["x"][0].shape and np.array_equal(run.x0, _REPLAYED["x"][0])
    return ReplayParams(_REPLAYED["tau"], _REPLAYED["x"], _REPLAYED["K"], run.scenario.dt)


REPLAY = flexbase.register_controller(flexbase.ControlLaw(
    name="test-replay", description="replays a run's torques (a test's torque-kind law)", kind="torque",
    torque=replay_torque, prepare=_replay_prepare, tracks_exactly=False, respects_limits=False,
))


def _bad(**changes):
    return replace(DLS, **changes)


@pytest.mark.parametrize("law, field", [
    (_bad(name="My Law"), "name"),
    (_bad(description=""), "description"),
    (_bad(tracks_exactly=None), "tracks_exactly"),
    (_bad(kind="jerk"), "kind"),
    (_bad(resolve=dls_resolve.py_func), "resolve"),
    (_bad(torque=replay_torque), "torque"),
    (_bad(gains=[DLS_GAINS[0]]), "gains"),
    (_bad(gains=(DLS_GAINS[0], DLS_GAINS[0])), r"gains\[1\]\.name"),
    (_bad(gains=(replace(DLS_GAINS[0], name="kp"),)), r"gains\[0\]\.name"),
    (_bad(gains=(replace(DLS_GAINS[0], unit=""),)), r"gains\[0\]\.unit"),
    (_bad(gains=(replace(DLS_GAINS[0], rule=True),)), r"gains\[0\]\.default"),
    (_bad(gains=(replace(DLS_GAINS[0], default=None),)), r"gains\[0\]\.default"),
    (_bad(gains=(replace(DLS_GAINS[0], default=None, rule=True),)), r"gains\[0\]\.rule"),
    (_bad(gains=(replace(DLS_GAINS[0], default=float("nan")),)), r"gains\[0\]\.default"),
    (_bad(reference=3), "reference"),
    ("not a law", "CONTROLLER"),
])
def test_a_bad_declaration_is_refused_in_one_line_naming_the_module_and_the_field(law, field):
    with pytest.raises(FlexbaseError) as err:
        check_law(law, "my_package.my_law")
    message = str(err.value)
    assert "\n" not in message and re.match(rf"controller my_package\.my_law: {field}: ", message), message


def test_every_controller_declares_the_contract_and_one_is_recommended():
    listed = flexbase.cli.catalogue()["controllers"]
    names = [c["name"] for c in listed]
    assert set(names) >= {"pinv-vs", "pinv", "extended-jacobian", "singularity-consistent", "rns", "test-dls"}
    for c in listed:
        assert isinstance(c["tracks_exactly"], bool) and isinstance(c["respects_limits"], bool), c
        assert c["kind"] in ("acceleration", "torque")
        assert all(g["unit"] and (g["rule"] or np.isfinite(g["default"])) for g in c["gains"]), c
    assert sum(c["recommended"] for c in listed) == 1
    assert next(c for c in listed if c["name"] == "qp-vs")["respects_limits"] is True  # the torque limits


def test_a_name_is_taken_once_and_a_second_recommended_controller_is_refused():
    with pytest.raises(FlexbaseError, match=r"name: 'pinv' is already the controller of flexbase\.controllers\.pinv"):
        flexbase.register_controller(replace(DLS, name="pinv"))
    with pytest.raises(FlexbaseError, match=r"recommended: 'pinv-bvs-sd-zvd' .* is the recommended controller"):
        flexbase.register_controller(replace(DLS, name="test-dls-2", recommended=True))
    assert flexbase.register_controller(DLS) is DLS  # the same declaration again: nothing changes


def test_a_gain_is_read_by_name_in_every_controller():
    """The rule's gains and the defaults land at the index each law reads (gain_index), whatever their order."""
    for law in controllers().values():
        for g in law.gains:
            assert law.gains[gain_index(law.gains, g.name)] is g
    with pytest.raises(FlexbaseError, match=r"gains: no gain 'rho' is declared; declared: damping"):
        gain_index(DLS_GAINS, "rho")


def test_a_law_defined_in_a_test_file_runs_in_flexbase_run_and_benchmark(tmp_path, capsys):
    """register_controller at this module's top: `flexbase run` takes it by name, and `flexbase benchmark` runs it in
    its worker processes (which import this module again)."""
    scenario = tmp_path / "short.toml"
    scenario.write_text(short_scenario("test-dls"))
    assert cli.main(["run", str(scenario), "--out", str(tmp_path / "run"), "--no-plots"]) == 0
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["controller"] == "test-dls" and summary["completed"]
    assert summary["settings"]["gains"]["damping"] == 0.05  # its own gain, by name, with its default
    # bounded but not exact: the tip lags by about lambda^2 / |J J^T| of its acceleration, well within the path
    assert 0 < summary["max_tip_error_m"] < 0.01
    capsys.readouterr()
    assert cli.main(["benchmark", str(scenario), "--methods", "test-dls", "--draws", "0", "--workers", "1",
                     "--no-plots", "--out", str(tmp_path / "bench")]) == 0
    result = json.loads((tmp_path / "bench" / "benchmark.json").read_text())
    rows = {r["method"]: r for r in result["rows"]}
    assert set(rows) == {"pinv", "pinv-vs", "test-dls"} and rows["test-dls"]["completed"], result["rows"]


def test_a_torque_kind_law_plugs_into_the_loop_and_the_controller_object():
    """A torque-kind controller whose prepare hook holds a pinv run's torques and states: replayed open loop (K = 0)
    and with feedback on the replayed states (K != 0, x = x* so it adds nothing), the plant runs the same motion bit
    for bit (same torques, same plant steps); Controller.step returns the replayed torque."""
    base = load_scenario("paper-fast").replace(duration=0.3, settle=0.1, controller="pinv")
    ref = flexbase.simulate(base)
    x = np.concatenate([ref.xi, ref.q, ref.vb, ref.dq], axis=1)
    for K in (np.zeros((3, 8)), np.random.default_rng(3).normal(size=(3, 8))):
        _REPLAYED.update(tau=ref.tau.copy(), x=np.ascontiguousarray(x), K=K)
        run = flexbase.simulate(base.replace(controller="test-replay"))
        assert run.completed
        for name in ("xi", "q", "vb", "dq", "tau", "tip", "det_jvs", "ab"):
            np.testing.assert_array_equal(getattr(run, name), getattr(ref, name), err_msg=name)
        assert np.all(run.vs_active == 1.0) and np.all(run.b_b == 0.0)
    ctrl = flexbase.Controller.from_scenario(base.replace(controller="test-replay"))
    i = 123
    np.testing.assert_array_equal(ctrl.step(ref.t[i], ref.xi[i], ref.q[i], ref.vb[i], ref.dq[i]), ref.tau[i])


def _package_with_entry_point(root: Path, name: str = "flexlaw", body: str = "") -> None:
    """A package ``name`` and its installed metadata (a dist-info folder on the path, as pip leaves it) declaring the
    entry point ``flex-law = name:CONTROLLER`` in the group flexbase.controllers."""
    (root / name).mkdir()
    (root / name / "__init__.py").write_text(body or '''
import numpy as np
import flexbase
from flexbase._jit import jit
from flexbase.dynamics.linalg import det_jvs, right_pinv
from flexbase.structs import ControlOutput


@jit
def resolve(inp, p):
    return ControlOutput(right_pinv(inp.J), np.zeros(inp.J.shape[1]), det_jvs(inp.J, inp.H_bm), 0.0, False)


CONTROLLER = flexbase.ControlLaw(name="flex-law", description="pinv from an installed package", resolve=resolve,
                                 tracks_exactly=True, respects_limits=False)
''')
    info = root / f"{name}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[flexbase.controllers]\nflex-law = {name}:CONTROLLER\n")


def _flexbase(*args, cwd, env):
    return subprocess.run([sys.executable, "-m", "flexbase.cli", *args], capture_output=True, text=True, cwd=cwd,
                          env=env, timeout=900)


def test_a_law_from_an_installed_package_runs_in_flexbase_run_and_benchmark(tmp_path):
    """An entry point of an installed package (its dist-info on the path) is a controller of every flexbase
    process: `flexbase list`, `run` and `benchmark` (whose worker processes find it the same way).  numba's
    NUMBA_DISABLE_JIT keeps this test from compiling the loop for a package in a new folder each time (the law
    defined in this file runs compiled, above)."""
    _package_with_entry_point(tmp_path)
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "NUMBA_DISABLE_JIT": "1"}
    listed = json.loads(_flexbase("list", "--json", cwd=tmp_path, env=env).stdout)["controllers"]
    assert {"name": "flex-law", "tracks_exactly": True}.items() <= next(c for c in listed
                                                                        if c["name"] == "flex-law").items()
    (tmp_path / "short.toml").write_text(short_scenario("flex-law"))
    done = _flexbase("run", "short.toml", "--out", "run", "--no-plots", cwd=tmp_path, env=env)
    assert done.returncode == 0, done.stderr
    (tmp_path / "pinv.toml").write_text(short_scenario("pinv"))  # flex-law is not known in this process
    pinv = flexbase.simulate(load_scenario(tmp_path / "pinv.toml"))
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["controller"] == "flex-law"  # pinv's law, run as Python there: pinv's run to rounding
    assert summary["max_tip_error_m"] == pytest.approx(pinv.summary()["max_tip_error_m"], abs=1e-10)
    assert summary["peak_base_deflection_m"] == pytest.approx(pinv.summary()["peak_base_deflection_m"], abs=1e-10)
    done = _flexbase("benchmark", "short.toml", "--methods", "flex-law", "--draws", "0", "--workers", "1",
                     "--no-plots", "--out", "bench", cwd=tmp_path, env=env)
    assert done.returncode == 0, done.stderr
    rows = json.loads((tmp_path / "bench" / "benchmark.json").read_text())["rows"]
    assert next(r for r in rows if r["method"] == "flex-law")["completed"]


@pytest.mark.parametrize("body, pattern", [
    ("raise ImportError('no such thing')", r"controller entry point flex-law = 'flexlaw:CONTROLLER': cannot be "
                                           r"loaded: ImportError: no such thing"),
    ("import flexbase\nCONTROLLER = flexbase.ControlLaw(name='flex-law', description='x', resolve=len, "
     "tracks_exactly=True, respects_limits=False)",
     r"controller entry point flex-law = 'flexlaw:CONTROLLER': resolve: a controller of kind 'acceleration' needs "
     r"a numba-compiled resolve"),
])
def test_a_broken_entry_point_is_one_line_naming_it(tmp_path, body, pattern):
    _package_with_entry_point(tmp_path, body=body)
    done = _flexbase("list", cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(tmp_path)})
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1 and re.match("flexbase: error: " + pattern, lines[0]), done.stderr


def test_a_package_module_with_a_bad_declaration_is_named(tmp_path):
    """A module of flexbase/controllers/ is found by the scan: a bad CONTROLLER there is a one-line error naming it."""
    import shutil

    src = Path(flexbase.__file__).parent
    shutil.copytree(src, tmp_path / "flexbase", ignore=shutil.ignore_patterns("__pycache__"))
    (tmp_path / "flexbase" / "controllers" / "my_law.py").write_text(
        "from .base import ControlLaw\nfrom .pinv import resolve\n"
        "CONTROLLER = ControlLaw(name='my-law', description='two\\nlines', resolve=resolve, tracks_exactly=True, "
        "respects_limits=False)\n")
    done = _flexbase("list", cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(tmp_path)})
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and lines == [
        "flexbase: error: controller flexbase.controllers.my_law: description: must be one non-empty line"
    ], done.stderr


def test_get_controller_lists_every_name():
    with pytest.raises(FlexbaseError, match=r"controller: unknown 'nope'; allowed: .*pinv-vs.*test-dls"):
        get_controller("nope")
