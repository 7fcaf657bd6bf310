"""One declaration per concept: DEVELOPING.md's two recipes performed on a copy of the package, and a path type
declared in a test and run end to end."""

from __future__ import annotations

import difflib
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import ROOT, short_scenario

from flexbase.cli import main
from flexbase.controllers.trajectory import line_plan
from flexbase.errors import FlexbaseError
from flexbase.loop.paths import PATH_TYPES, PathType
from flexbase.loop.scenario import load_scenario
from flexbase.loop.simulate import simulate
from flexbase.values import as_float_array

SRC = ROOT / "src" / "flexbase"
DEVELOPING = (ROOT / "DEVELOPING.md").read_text()
#: The modification time given to the files a recipe edits: numba's cache index checks a source's time, so the
#: next run of this test loads what the first compiled.
FIXED_MTIME = 1_700_000_000


def _section(title: str) -> str:
    return DEVELOPING.split(f"\n## {title}")[1].split("\n## ")[0]


def _measured(section: str) -> tuple[int, int]:
    """The files and lines DEVELOPING.md says a recipe takes (``**N files, M lines**``)."""
    match = re.search(r"\*\*(\d+) files?, (\d+) lines?\*\*", section)
    return int(match[1]), int(match[2])


def _changes(tree: Path) -> dict[str, int]:
    """The files of ``tree`` that differ from the package's (their path in it) -> the lines added to them."""
    out = {}
    for path in sorted(tree.rglob("*.py")):
        old = SRC / path.relative_to(tree)
        diff = list(difflib.ndiff(old.read_text().splitlines() if old.exists() else [], path.read_text().splitlines()))
        if any(d.startswith(("+ ", "- ")) for d in diff):
            assert not any(d.startswith("- ") for d in diff), path  # a recipe only adds
            out[path.relative_to(tree).as_posix()] = sum(1 for d in diff if d.startswith("+ "))
    return out


def _insert_after(path: Path, anchor: str, text: str) -> None:
    lines = path.read_text().splitlines(keepends=True)
    at = [i for i, line in enumerate(lines) if anchor in line]
    assert len(at) == 1, (path, anchor)
    lines.insert(at[0] + 1, text + "\n")
    path.write_text("".join(lines))


@pytest.fixture(scope="module")
def recipes(tmp_path_factory):
    """A copy of the package with both recipes of DEVELOPING.md applied as it writes them, a short run of the new
    controller there (CLI, in a subprocess with PYTHONPATH at the copy) and what that copy says of the run."""
    root = tmp_path_factory.mktemp("recipes")
    tree = root / "flexbase"
    shutil.copytree(SRC, tree, ignore=shutil.ignore_patterns("__pycache__"))  # keeps the files' times (the cache)
    code = _section("Adding a controller").split("```python\n")[1].split("```")[0]
    (tree / "controllers" / "my_law.py").write_text(code)
    block = _section("Logging one more signal").split("```\n")[1].split("```")[0]
    for marker, text in re.findall(r"^# (loop/\w+\.py), [^\n]*\n(.*?)(?=^# |\Z)", block, re.MULTILINE | re.DOTALL):
        anchor = re.search(rf"^# {re.escape(marker)}[^`\n]*`([^`]+)`", block, re.MULTILINE)[1]  # "after `LINE`"
        _insert_after(tree / marker, anchor, text.rstrip("\n"))
    for path in (tree / "controllers" / "my_law.py", tree / "loop" / "log.py", tree / "loop" / "kernels.py"):
        os.utime(path, (FIXED_MTIME, FIXED_MTIME))
    (root / "short.toml").write_text(short_scenario("my-law"))
    env = {**os.environ, "PYTHONPATH": str(root)}

    def flexbase(*args):
        return subprocess.run([sys.executable, "-m", "flexbase.cli", *args], capture_output=True, text=True, cwd=root,
                              env=env, timeout=1800)

    run = flexbase("run", "short.toml", "--out", "run", "--no-plots")
    assert run.returncode == 0, run.stderr
    listed = json.loads(flexbase("list", "--json").stdout)["controllers"]
    probe = subprocess.run([sys.executable, "-c", """
import json
from flexbase.analysis.identify import read_log
from flexbase.loop.scenario import load_scenario
s = load_scenario("short.toml")
log = read_log("run/timeseries.csv", s.robot)
print(json.dumps({"columns": s.log_columns, "rows": len(log.t)}))
"""], capture_output=True, text=True, cwd=root, env=env, timeout=600)
    assert probe.returncode == 0, probe.stderr
    return tree, root / "run", listed, json.loads(probe.stdout)


def test_adding_a_controller_takes_one_file_as_developing_says_and_it_runs(recipes):
    tree, run, listed, _ = recipes
    changes = _changes(tree)
    new = {f: n for f, n in changes.items() if f.startswith("controllers/")}
    assert list(new) == ["controllers/my_law.py"] and not (SRC / "controllers" / "my_law.py").exists()
    assert (len(new), sum(new.values())) == _measured(_section("Adding a controller"))
    summary = json.loads((run / "summary.json").read_text())
    assert summary["controller"] == "my-law" and summary["completed"]
    assert summary["settings"]["gains"]["damping"] == 0.01  # its gain, by name, with its default
    law = next(c for c in listed if c["name"] == "my-law")
    assert law["tracks_exactly"] is False and law["gains"][0]["unit"] == "m"
    # damped least squares lags the path by about lambda^2 / |J J^T| of the commanded acceleration: small, not zero
    assert 0 < summary["max_tip_error_m"] < 1e-3


def test_logging_one_signal_takes_two_lines_in_two_files_as_developing_says_and_every_reader_sees_it(recipes):
    tree, run, _, probe = recipes
    changes = {f: n for f, n in _changes(tree).items() if not f.startswith("controllers/")}
    assert sorted(changes) == ["loop/kernels.py", "loop/log.py"]
    assert (len(changes), sum(changes.values())) == _measured(_section("Logging one more signal"))
    frame = pd.read_csv(run / "timeseries.csv")
    assert list(frame.columns)[-1] == "power" and probe["columns"] == len(frame.columns)  # the estimates count it
    assert probe["rows"] == len(frame)  # identify's reader takes the run's own CSV
    tau, dq = frame[[f"tau_{j}" for j in (1, 2, 3)]].to_numpy(), frame[[f"dq_{j}" for j in (1, 2, 3)]].to_numpy()
    expected = np.sum(tau * dq, axis=1)
    np.testing.assert_allclose(frame["power"], expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())
    assert np.abs(expected).max() > 1.0  # the arm moves: a signal, not zeros


def _end_point(value, robot):
    return as_float_array("path.end", value, robot.m)


def _as_line(values, p0):
    return {"displacement": values["end"] - p0, "duration": values["duration"]}


LINE = PATH_TYPES["line"]
#: A path type declared here: the straight line to an absolute end point (key ``end``) instead of by a displacement.
TO_POINT = PathType(
    name="to-point",
    description="straight line from the initial tip to the point end",
    keys={"end": _end_point, "duration": LINE.keys["duration"]},
    plan=lambda values, p0, shaper=None: line_plan(p0, values["end"] - p0, values["duration"]),
    path_error=lambda tip, values, p0: LINE.path_error(tip, _as_line(values, p0), p0),
)
POINT = """robot = "paper-3r"
settle = 0.2
[initial]
q = [0.0, 0.5, 0.5]
[path]
type = "to-point"
end = [{x}, {y}]
duration = 0.3
[gains]
g_b = 30.0
"""


def test_a_path_type_is_one_declaration(tmp_path, monkeypatch):
    """Declared once (its keys and checks, plan and distance from its path): read from a scenario file,
    checked, run, summarised and re-run from its folder; the same motion as the line to the same point."""
    monkeypatch.setitem(PATH_TYPES, "to-point", TO_POINT)
    line_run = simulate(load_scenario("paper-fast").replace(displacement=[-0.1, 0.0], duration=0.3, settle=0.2))
    end = line_run.info.path_start + np.array([-0.1, 0.0])
    (tmp_path / "p.toml").write_text(POINT.format(x=repr(float(end[0])), y=repr(float(end[1]))))
    scenario = load_scenario(tmp_path / "p.toml")
    assert scenario.path_values()["end"].tolist() == end.tolist() and scenario.displacement is None
    run = simulate(scenario)
    np.testing.assert_allclose(run.tip, line_run.tip, rtol=0, atol=1e-12)  # end - p0 is -0.1 to rounding
    summary, reference = run.summary(), line_run.summary()
    assert summary["path_end_time_s"] == reference["path_end_time_s"] == 0.3
    assert summary["max_path_error_m"] == pytest.approx(reference["max_path_error_m"], abs=1e-12)
    assert main(["run", str(tmp_path / "p.toml"), "--out", str(tmp_path / "a"), "--no-plots"]) == 0
    assert json.loads((tmp_path / "a" / "summary.json").read_text())["settings"]["path"] == {
        "type": "to-point", "duration": 0.3, "end": end.tolist()}
    assert main(["run", str(tmp_path / "a"), "--out", str(tmp_path / "b"), "--no-plots"]) == 0
    assert (tmp_path / "b" / "timeseries.csv").read_bytes() == (tmp_path / "a" / "timeseries.csv").read_bytes()
    for changes, message in (
        ({"path_keys": {}}, r"path\.end: required key is missing \(path type to-point\)"),
        ({"displacement": [0.1, 0.0]}, r"path\.displacement: belongs to path type line, not to-point; allowed: "
                                       r"type, end, duration"),
        ({"path_keys": {"end": [1.0]}}, r"path\.end: "),
        ({"path_keys": {"end": [0.4, 0.0], "radius": 2.0}}, r"path\.radius: unknown key; allowed: type, "
                                                            r"displacement, duration, .*, end$"),
    ):
        with pytest.raises(FlexbaseError, match=message):
            scenario.replace(**changes)
    with pytest.raises(FlexbaseError, match=r"path\.end: belongs to path type to-point, not line"):
        load_scenario("paper-fast").replace(path_keys={"end": [0.4, 0.0]})
