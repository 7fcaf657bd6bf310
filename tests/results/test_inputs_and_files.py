"""Bad input gets one clear line; result files follow SPEC section 5; diverged runs still write them."""

import json
import re
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from flexbase.errors import FlexbaseError
from flexbase.loop.scenario import load_scenario
from flexbase.loop.simulate import simulate
from flexbase.robots.model import PlanarChain, Robot, paper_3r
from flexbase.robots.schema import load_robot

PAPER = """robot = "paper-3r"
[initial]
q = [0.0, 0.5, 0.5]
[path]
type = "line"
displacement = [-1.0, 0.0]
duration = 9.0
"""


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "flexbase.cli", *args], capture_output=True, text=True, cwd=cwd)


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def chain(**changes):
    base = dict(base_axes=[[1.0, 0.0]], base_mass=5.0, link_lengths=[0.4, 0.3, 0.2], link_masses=[1.0, 1.0, 0.5],
                link_com=[0.2, 0.15, 0.1], link_inertia=[0.01, 0.01, 0.002])
    base.update(changes)
    return PlanarChain(**base)


@pytest.mark.parametrize("field, changes", [
    ("base.mass", {"base_mass": 0.0}),
    ("links.masses", {"link_masses": [1.0, -1.0, 0.5]}),
    ("links.inertia", {"link_inertia": [0.01, 0.0, 0.002]}),
    ("links.masses", {"link_masses": [1.0, 1.0]}),
    ("links.inertia", {"link_inertia": [0.01, float("nan"), 0.002]}),
])
def test_bad_robot_parameters_name_the_field(field, changes):
    with pytest.raises(FlexbaseError, match=field):
        chain(**changes)


@pytest.mark.parametrize(
    "K_b, field", [(0.0, "base.stiffness"), (-500.0, "base.stiffness"), (float("inf"), "base.stiffness")]
)
def test_bad_stiffness(K_b, field):
    with pytest.raises(FlexbaseError, match=field):
        Robot(name="r", k=1, n=3, task="position-2d", K_b=K_b, D_b=1.0, D_m=0.05, planar=chain())


def test_unknown_preset():
    with pytest.raises(FlexbaseError, match="robot: unknown preset 'paper-4r'.*paper-3r"):
        load_robot("paper-4r")


@pytest.mark.parametrize(
    "text, pattern",
    [
        (PAPER.replace("q = [0.0, 0.5, 0.5]", "q = [0.0, 0.5]"), r"initial\.q: must have 3 values, got 2"),
        (PAPER + "[gains]\nkp = nan\n", r"gains\.kp: must be finite"),
        (PAPER.replace("[-1.0, 0.0]", "[-1.0, inf]"), r"path\.displacement: must be finite"),
        (PAPER.replace("duration = 9.0", "duration = 0.0"), r"path\.duration: must be > 0"),
        (PAPER + "colour = 'red'\n", r"colour: unknown key"),
        (PAPER + "[gains]\nk_p = 1.0\n", r"gains\.k_p: unknown key; allowed: kp, kv, g_b, b_b_threshold"),
        (
            PAPER.replace('robot = "paper-3r"', 'robot = "paper-3r"\ncontroller = "pid"'),
            r"controller: unknown 'pid'; allowed: .*pinv-vs",
        ),
        (
            PAPER.replace('robot = "paper-3r"', 'robot = "paper-3r"\nplant = "bullet"'),
            r"plant: unknown 'bullet'; allowed: pinocchio, mujoco",
        ),
        (PAPER.replace("duration = 9.0\n", ""), r"path\.duration: required key is missing"),
        (PAPER.replace('robot = "paper-3r"', 'robot = "nope"'), r"robot: unknown preset 'nope'"),
        (PAPER + "[gains]\ng_b = [1.0, 2.0]\n", r"gains\.g_b: must be a scalar, 1 values or a 1x1 matrix"),
        (PAPER.replace("duration = 9.0", "duration = [9.0, 3.0]"), r"path\.duration: must be a single number"),
        (PAPER + "[simulation]\nsubsteps = true\n", r"simulation\.substeps: must be a whole number from 1 to 1000"),
        (PAPER + "[simulation]\nseed = 1.5\n", r"simulation\.seed: must be a whole number"),
        (
            PAPER.replace('robot = "paper-3r"', 'robot = "paper-3r"\ncontrol_rate = 0.1'),
            r"control_rate: 0\.1 Hz must give",
        ),
        (PAPER.replace('robot = "paper-3r"', 'robot = "paper-3r"\nsettle = 0.0005'), r"whole number of steps"),
    ],
)
def test_bad_scenario_files(tmp_path, text, pattern):
    with pytest.raises(FlexbaseError, match=pattern):
        load_scenario(write(tmp_path, text))


def test_unknown_scenario_name():
    with pytest.raises(FlexbaseError, match="scenario: unknown 'paper-medium'; allowed: .*paper-fast.*paper-slow"):
        load_scenario("paper-medium")


def test_path_out_of_reach_is_refused_before_the_run(tmp_path):
    scenario = load_scenario(write(tmp_path, PAPER.replace("[-1.0, 0.0]", "[-2.0, 0.0]")))
    with pytest.raises(FlexbaseError, match=r"path\.displacement: the path leaves the reachable workspace"):
        simulate(scenario)
    out = tmp_path / "out"
    proc = cli("run", write(tmp_path, PAPER.replace("[-1.0, 0.0]", "[-2.0, 0.0]")), "--out", str(out))
    assert proc.returncode == 2
    assert not out.exists()


def test_cli_errors_are_one_line_without_traceback(tmp_path):
    for args in (["run", "paper-medium"], ["run", write(tmp_path, PAPER + "colour = 1\n")],
                 ["run", str(tmp_path / "missing.toml")], ["run", "paper-slow", "--duration", "-1"]):
        proc = cli(*args)
        assert proc.returncode == 2, args
        assert "Traceback" not in proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("flexbase: error: "), proc.stderr
    for args in (
        ["run", "paper-slow", "--controller", "pid"],
        ["run", "paper-slow", "--duration", "abc"],
        ["list", "--xml"],
    ):
        proc = cli(*args)  # argparse's own checks: one line too
        assert proc.returncode == 2 and "Traceback" not in proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "invalid choice: 'pid'" in cli("run", "paper-slow", "--controller", "pid").stderr


def test_unusable_output_folder_and_folder_as_scenario_are_refused_before_running(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    for args, pattern in ((["run", "paper-fast", "--out", str(blocker / "run")], "--out: cannot create .* is a file"),
                          (["run", "paper-fast", "--out", str(blocker)], "--out: cannot create .* is a file"),
                          (["run", str(tmp_path)], "scenario: .* is a folder; allowed: .*paper-fast")):
        proc = cli(*args)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and re.search(pattern, lines[0]), proc.stderr
        assert "simulated" not in proc.stderr and proc.stdout == ""


SPEC_COLUMNS = ["t", "xi_1", "vb_1", "ab_1", "q_1", "q_2", "q_3", "dq_1", "dq_2", "dq_3", "tau_1", "tau_2", "tau_3",
                "tip_x", "tip_y", "tip_des_x", "tip_des_y", "tip_err", "det_jvs", "b_b", "vs_active",
                "arm_com_x", "arm_com_y", "arm_com_ax", "arm_com_ay"]
SPEC_KEYS = {"scenario", "controller", "plant", "completed", "status", "t_end", "peak_base_deflection_m",
             "residual_base_deflection_m", "max_tip_error_m", "rms_tip_error_m", "max_joint_speed_rad_s",
             "singularity_crossings_s", "vs_off_intervals_s", "wall_time_s"}


def test_run_files_follow_the_spec(tmp_path):
    out = tmp_path / "fast"
    proc = cli("run", "paper-fast", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    df = pd.read_csv(out / "timeseries.csv")
    assert list(df.columns)[: len(SPEC_COLUMNS)] == SPEC_COLUMNS
    assert len(df) == 6001 and df["t"].iloc[-1] == pytest.approx(6.0)
    summary = json.loads((out / "summary.json").read_text())
    assert SPEC_KEYS <= set(summary)
    assert summary["scenario"] == "paper-fast" and summary["plant"] == "pinocchio" and summary["completed"] is True
    # the summary is what the time series says
    assert summary["peak_base_deflection_m"] == pytest.approx(df["xi_1"].abs().max(), rel=1e-9)
    assert summary["max_tip_error_m"] == pytest.approx(df["tip_err"].max(), rel=1e-9)
    tip_err = np.hypot(df["tip_des_x"] - df["tip_x"], df["tip_des_y"] - df["tip_y"])
    np.testing.assert_allclose(df["tip_err"], tip_err, atol=1e-12)
    # the desired path is the quintic line: 1 m in -x, starting at the initial tip, reached at T = 3 s
    assert df["tip_des_x"].iloc[0] - df["tip_des_x"].iloc[-1] == pytest.approx(1.0, abs=1e-9)
    assert df.loc[df["t"] >= 3.0, "tip_des_x"].nunique() == 1
    assert (out / "figure.png").stat().st_size > 10_000


def test_diverged_run_still_writes_its_files(tmp_path):
    out = tmp_path / "ext"
    proc = cli("run", "paper-slow", "--controller", "extended-jacobian", "--out", str(out), "--no-plots")
    assert proc.returncode == 3
    assert "diverged" in proc.stderr and "Traceback" not in proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False and summary["status"] == "diverged" and summary["message"]
    df = pd.read_csv(out / "timeseries.csv")
    assert len(df) > 100 and df["t"].iloc[-1] == pytest.approx(summary["t_end"])
    assert np.isfinite(df.to_numpy()).all()


def test_list_json():
    proc = cli("list", "--json")
    assert proc.returncode == 0
    cat = json.loads(proc.stdout)
    assert set(cat) >= {"presets", "scenarios", "controllers"}
    names = {g: {item["name"] for item in cat[g]} for g in cat}
    assert {"paper-3r"} <= names["presets"]
    assert {"paper-slow", "paper-fast"} <= names["scenarios"]
    assert {"pinv-vs", "pinv", "extended-jacobian", "singularity-consistent", "rns"} <= names["controllers"]
    assert all(item["description"] for g in cat for item in cat[g])


def test_paper_robot_is_the_spec_robot():
    r = paper_3r()
    c = r.planar
    assert (r.k, r.n, r.m) == (1, 3, 2)
    np.testing.assert_allclose(c.link_lengths, [0.4, 0.3, 0.2])
    np.testing.assert_allclose(c.link_masses, [1.0, 1.0, 0.5])
    np.testing.assert_allclose(c.link_inertia, c.link_masses * c.link_lengths**2 / 12)
    assert c.base_mass == 5.0 and r.K_b[0, 0] == 500.0 and r.D_b[0, 0] == 1.0
    np.testing.assert_allclose(r.D_m, 0.05)
