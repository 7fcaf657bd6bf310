"""Sweeps and singularity statistics for any robot (issue 10): the start rule ``nearest`` by inverse kinematics on a
real arm on its elastic mount under gravity, checked against Pinocchio's forward kinematics, the URDF's own joint
limits and an independently solved base equilibrium; outside points; a tiny 3-D sweep end to end; bad input."""

import json
import warnings

import numpy as np
import pandas as pd
import pinocchio as pin
import pytest
from scipy.linalg import null_space
from scipy.optimize import fsolve

from flexbase.analysis.ik import TipIK
from flexbase.analysis.sweep import load_sweep, run_sweep
from flexbase.cli import main
from flexbase.dynamics.pinocchio import build_pinocchio
from flexbase.errors import FlexbaseError
from flexbase.robots.schema import load_robot

Q_REF = [0.0, -0.3, 0.0, 0.9, 0.0, 1.2, 0.0]  # xarm7-mount-line's start, rad

TINY = f"""# tiny 3-D sweep: xArm 7 on its tilting mount under gravity
robot = "xarm7-mount"
controllers = ["pinv"]
settle = 0.1
[start]
x = [0.25, 0.81, 3]
y = [0.0, 0.0, 1]
z = [0.35, 0.35, 1]
q_ref = {Q_REF}
[path]
directions = [[0.0, 1.0, 0.0]]
lengths = [0.03]
durations = [0.2]
[success]
max_tip_error_m = 1.0e-3
"""


@pytest.fixture(scope="module")
def xarm():
    robot = load_robot("xarm7-mount")
    return robot, TipIK(robot), build_pinocchio(robot)


def _equilibrium(robot, pm, q):
    """The base deflection (k,) with K_b xi + g_b(xi, q) = 0, solved here by scipy from Pinocchio's gravity."""
    k = robot.k

    def residual(xi):
        return robot.K_b @ xi + pin.computeGeneralizedGravity(pm.model, pm.data, np.concatenate([xi, q]))[:k]

    with warnings.catch_warnings():  # MINPACK's "not making good progress" at its last digits: the residual decides
        warnings.simplefilter("ignore", RuntimeWarning)
        xi = fsolve(residual, np.zeros(k), xtol=1e-12)
    assert np.linalg.norm(residual(xi)) < 1e-8
    return xi


def _tip_at_equilibrium(robot, pm, q):
    """Tip (3,) [m] with the base at its equilibrium (:func:`_equilibrium`)."""
    xi = _equilibrium(robot, pm, q)
    pin.framesForwardKinematics(pm.model, pm.data, np.concatenate([xi, q]))
    return pm.data.oMf[pm.tip_id].translation.copy()


def _urdf_limits(robot):
    """The arm joints' limits (n, 2) from Pinocchio's own reading of the unmodified URDF."""
    model = pin.buildModelFromUrdf(str(robot.urdf))
    names = [f"joint{j}" for j in range(1, 8)]
    idx = [model.joints[model.getJointId(name)].idx_q for name in names]
    return np.column_stack([model.lowerPositionLimit[idx], model.upperPositionLimit[idx]])


def test_ik_reaches_the_point_within_the_urdf_limits_nearest_q_ref(xarm):
    """Tip at the point to < 1e-6 m (Pinocchio forward kinematics, base at its independently solved equilibrium),
    joints within the URDF's limits, and q - q_ref normal to the self-motion manifold (its tangent by finite
    differences of that forward kinematics) where no joint is at a limit: the nearest configuration."""
    robot, ik, pm = xarm
    limits = _urdf_limits(robot)
    start = _tip_at_equilibrium(robot, pm, np.array(Q_REF))
    for offset in ([0.0, 0.0, 0.0], [0.1, -0.15, 0.05], [-0.2, 0.2, -0.15]):
        point = start + offset
        q = ik.solve(point, Q_REF)
        assert q is not None
        assert np.linalg.norm(_tip_at_equilibrium(robot, pm, q) - point) < 1e-6
        assert np.all(q >= limits[:, 0]) and np.all(q <= limits[:, 1])
        h = 1e-6
        J = np.column_stack([(_tip_at_equilibrium(robot, pm, q + h * e) - _tip_at_equilibrium(robot, pm, q - h * e))
                             / (2 * h) for e in np.eye(7)])
        if np.all((q > limits[:, 0] + 1e-6) & (q < limits[:, 1] - 1e-6)):
            tangent = null_space(J)
            assert np.linalg.norm(tangent.T @ (q - Q_REF)) < 1e-5 * max(1.0, np.linalg.norm(q - Q_REF))
    assert np.allclose(ik.solve(start, Q_REF), Q_REF, atol=1e-6)  # q_ref reaches its own tip: itself


def test_a_point_beyond_reach_is_outside(xarm):
    """Beyond every configuration's reach: no solution.  The reach here is measured by forward kinematics over
    2,000 random configurations within the joint limits (the point lies 3 cm beyond the farthest)."""
    robot, ik, pm = xarm
    rng = np.random.default_rng(1)
    limits = np.clip(_urdf_limits(robot), -np.pi, np.pi)
    Q = limits[:, 0] + rng.random((2000, 7)) * (limits[:, 1] - limits[:, 0])
    centre = ik.centre
    farthest = max(np.linalg.norm(_tip_at_equilibrium(robot, pm, q) - centre) for q in Q)
    direction = np.array([1.0, 0.0, 0.3]) / np.linalg.norm([1.0, 0.0, 0.3])
    assert ik.solve(centre + (farthest + 0.03) * direction, Q_REF) is None
    assert ik.solve(centre + 2 * ik.outer * direction, Q_REF) is None


def test_tiny_3d_sweep_runs_resumes_and_leaves_outside_points_out(tmp_path, xarm):
    robot, _, pm = xarm
    spec = tmp_path / "tiny3d.toml"
    spec.write_text(TINY)
    sweep = load_sweep(spec)
    assert sweep.points.shape == (3, 3) and np.isnan(sweep.starts[2]).all()  # (0.81, 0, 0.35) m: out of reach
    summary = run_sweep(sweep, tmp_path / "out", workers=1, progress=False)
    frame = pd.read_parquet(tmp_path / "out" / "table.parquet")
    errors = [json.loads(p.read_text()).get("error") for p in (tmp_path / "out" / "cases").glob("*.json")]
    assert summary["cases"] == summary["run_now"] == 2 and summary["errors"] == 0, errors  # (seen once under load)
    (share,) = summary["shares"]
    assert share["reachable_start_points"] == 2 and share["share"] == share["succeeded"] / 2
    assert sorted(frame.x0) == [0.25, 0.53] and set(frame.z0) == {0.35} and set(frame.dy) == {0.03}
    for p in ("success.png", "peak_deflection.png"):
        assert (tmp_path / "out" / p).stat().st_size > 0
    # the case starts with its tip at the point: the run's base starts at the equilibrium (its summary's, solved
    # here independently) at which the IK's configuration puts the tip there
    case = json.loads(next((tmp_path / "out" / "cases").glob("*.json")).read_text())
    row = frame.set_index("case_id").loc[case["case_id"]]
    q0 = row[[f"q0_{j}" for j in range(1, 8)]].to_numpy(dtype=float)
    assert np.linalg.norm(_tip_at_equilibrium(robot, pm, q0) - [row.x0, row.y0, row.z0]) < 1e-6
    np.testing.assert_allclose(case["summary"]["base_equilibrium"], _equilibrium(robot, pm, q0), rtol=0, atol=1e-9)
    again = run_sweep(load_sweep(spec), tmp_path / "out", workers=1, progress=False, plots=False)
    assert again["skipped_already_stored"] == 2 and again["run_now"] == 0 and again["shares"] == summary["shares"]


@pytest.mark.parametrize("edit, field", [
    (("x = [0.25, 0.81, 3]\ny = [0.0, 0.0, 1]\nz = [0.35, 0.35, 1]", "points = [[0.3, 0.0]]"), "start.points[0]"),
    (("directions = [[0.0, 1.0, 0.0]]", "directions = [[0.0, 1.0]]"), "path.directions[0]"),
    (("z = [0.35, 0.35, 1]\n", ""), "start.z"),
    ((f"q_ref = {Q_REF}\n", ""), "start.q_ref"),
    ((f"q_ref = {Q_REF}", "q_ref = [0.0, 0.5, 0.5]"), "start.q_ref"),
    (("x = [0.25, 0.81, 3]\ny = [0.0, 0.0, 1]\nz = [0.35, 0.35, 1]", "points = [[0.3, 0.0, 0.4], [0.81, 0.0, 0.35]]"),
     "start.points[1]"),
    (('robot = "xarm7-mount"', 'robot = "paper-3r"'), "start.z"),
])
def test_bad_3d_sweep_files_exit_2_naming_the_field(tmp_path, capsys, edit, field):
    old, new = edit
    assert old in TINY
    spec = tmp_path / "bad.toml"
    spec.write_text(TINY.replace(old, new))
    with pytest.raises(FlexbaseError) as info:
        load_sweep(spec)
    assert str(info.value).startswith(field + ":") and "\n" not in str(info.value)
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out)]) == 2
    assert capsys.readouterr().err.strip() == f"flexbase: error: {info.value}"
    assert not out.exists()


def test_workspace_statistics_reach_the_whole_disc_of_a_planar_4r(tmp_path):
    """planar-4r-xy reaches every point of its 1.1 m disc (the links 0.4 + 0.3 + 0.25 + 0.15 m, none longer than
    the rest together): every workspace sample is solved, its configuration puts the tip there (Pinocchio), and
    its det J_vs is det [J; H_bm] from Pinocchio's Jacobian and mass matrix."""
    from flexbase.analysis.singularity_map import conditioning_statistics

    robot = load_robot("planar-4r-xy")
    summary = conditioning_statistics(robot, tmp_path, samples=20, seed=2, workspace=40)
    ws = pd.read_csv(tmp_path / "workspace_samples.csv")
    assert summary["workspace"]["reached"] == 40 == len(ws) and ws.reached.all()
    assert np.all(np.hypot(ws.x, ws.y) < 1.1)
    pm = build_pinocchio(robot)
    for _, row in ws.iloc[:10].iterrows():
        x = np.concatenate([np.zeros(2), row[[f"q_{j}" for j in range(1, 5)]].to_numpy(dtype=float)])
        J = pin.computeFrameJacobian(pm.model, pm.data, x, pm.tip_id, pin.LOCAL_WORLD_ALIGNED)[:2, 2:]
        assert np.linalg.norm(pm.data.oMf[pm.tip_id].translation[:2] - [row.x, row.y]) < 1e-6
        H_bm = pin.crba(pm.model, pm.data, x)[:2, 2:]
        assert row.det_jvs == pytest.approx(np.linalg.det(np.vstack([J, H_bm])), rel=1e-9, abs=1e-15)
    band = np.abs(ws.det_jvs) < 1.0 / summary["b_b_threshold"]
    assert summary["workspace"]["share_in_switched_off_band"] == pytest.approx(band.mean())
    assert (tmp_path / "workspace.png").exists() and (tmp_path / "distribution.png").exists()


def test_cli_singularity_map_of_a_real_arm_says_which_samples_are_which(tmp_path, capsys):
    out = tmp_path / "m"
    assert main(["singularity-map", "xarm7-mount", "--samples", "20", "--workspace-samples", "10",
                 "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("20 joint-space samples (uniform within the joint limits)")
    assert lines[1].startswith("10 workspace samples (tip points in the reach ball, IK nearest q_ref)")
    summary = json.loads((out / "summary.json").read_text())
    ws = pd.read_csv(out / "workspace_samples.csv")
    assert summary["workspace"]["reached"] + summary["workspace"]["outside"] == 10 == len(ws)
    assert ws.loc[~ws.reached, "q_1"].isna().all() and ws.loc[ws.reached, "det_jvs"].notna().all()
    limits = _urdf_limits(load_robot("xarm7-mount"))
    turn = limits[:, 1] - limits[:, 0] > 2 * np.pi  # a range beyond a turn holds every angle: drawn in [-pi, pi]
    limits[turn] = [-np.pi, np.pi]
    Q = pd.read_csv(out / "samples.csv")[[f"q_{j}" for j in range(1, 8)]].to_numpy()
    assert np.all(Q >= limits[:, 0]) and np.all(Q <= limits[:, 1])
    assert main(["singularity-map", "xarm7-mount", "--workspace-samples", "3", "--out", str(tmp_path / "n")]) == 2
    assert "--workspace-samples:" in capsys.readouterr().err and not (tmp_path / "n").exists()


def test_the_shipped_3d_sweep_is_1000_cases_of_a_7_joint_arm():
    """xarm7-mount-workspace (the benchmark's sweep): a 10 x 10 x 5 grid, every point solved, 2 s path + 2 s settle."""
    from flexbase.analysis.sweep import builtin_sweeps, plan, reachable

    sweep = load_sweep("xarm7-mount-workspace")
    assert "xarm7-mount-workspace" in builtin_sweeps() and sweep.grid == (10, 10, 5)
    assert sweep.durations == (2.0,) and sweep.scenario["settle"] == 2.0
    assert len(plan(sweep, reachable(sweep))) == 1000
