"""URDF robots: Pinocchio against MuJoCo built from the same URDF, user robots that fit and ones that do not."""

import json
import textwrap

import mujoco
import numpy as np
import pytest
from scipy.linalg import null_space

from flexbase import cli
from flexbase.controllers import get_controller
from flexbase.dynamics import build_pinocchio, pinocchio_terms
from flexbase.errors import FlexbaseError
from flexbase.model import load_robot
from flexbase.plants.mujoco_plant import build_mujoco, mass_and_bias
from flexbase.robot_file import load_robot_toml, reach_of
from flexbase.scenario import builtin_scenarios, load_scenario

from conftest import random_states

SHIPPED_URDF_ROBOTS = sorted({load_scenario(name).robot.name for name in builtin_scenarios()
                              if load_scenario(name).robot.urdf is not None})


def _link(name, mass=1.0, com=0.15, inertia=0.01):
    return (f'<link name="{name}"><inertial><origin xyz="{com} 0 0"/><mass value="{mass}"/>'
            f'<inertia ixx="{inertia}" ixy="0" ixz="0" iyy="{inertia}" iyz="0" izz="{inertia}"/></inertial>'
            f'<visual><geometry><mesh filename="package://nowhere/{name}.stl"/></geometry></visual></link>')


def _joint(name, kind, parent, child, xyz="0 0 0", axis="0 0 1"):
    limit = '<limit lower="-3" upper="3" effort="10" velocity="5"/>' if kind in ("revolute", "prismatic") else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="{axis}"/>{limit}</joint>')


def user_urdf(drop_inertia=None, extra=""):
    """A 4-joint planar arm nobody here wrote for: its own names, a continuous joint, a mesh that does not exist."""
    links = {"ground": '<link name="ground"/>', "sled": _link("sled", 6.0, 0.0, 0.05)}
    chain = [("shoulder_yaw", "continuous", "sled", "upper_arm", "0 0 0.1"),
             ("elbow", "revolute", "upper_arm", "forearm", "0.35 0 0"),
             ("wrist", "revolute", "forearm", "hand", "0.3 0 0"),
             ("finger", "revolute", "hand", "finger_link", "0.2 0 0")]
    for _, _, _, child, _ in chain:
        links[child] = _link(child, 0.8, 0.12, 0.008)
    if drop_inertia:
        links[drop_inertia] = f'<link name="{drop_inertia}"/>'
    joints = [_joint("rail", "prismatic", "ground", "sled", axis="1 0 0")]
    joints += [_joint(n, kind, p, c, xyz) for n, kind, p, c, xyz in chain]
    joints.append(_joint("pen_mount", "fixed", "finger_link", "pen_tip", "0.15 0 0"))
    links["pen_tip"] = '<link name="pen_tip"/>'
    return f'<robot name="my_arm">{"".join(links.values())}{"".join(joints)}{extra}</robot>'


def write_user_robot(folder, urdf=None, base=None, **keys):
    """Robot TOML + URDF + scenario TOML in ``folder``; returns the scenario path."""
    (folder / "my_arm.urdf").write_text(urdf or user_urdf())
    top = {"urdf": '"my_arm.urdf"', "tip_frame": '"pen_tip"', "task": '"position-2d"', "joint_damping": "0.05"}
    top.update(keys)
    base = base if base is not None else [('"rail"', "800.0", "1.5")]
    text = "".join(f"{k} = {v}\n" for k, v in top.items())
    text += "".join(f"[[base]]\njoint = {j}\nstiffness = {s}\ndamping = {d}\n" for j, s, d in base)
    (folder / "my_robot.toml").write_text(text)
    scenario = folder / "my_scenario.toml"
    scenario.write_text(textwrap.dedent("""\
        # a user's arm
        robot = "my_robot.toml"
        settle = 0.5
        [initial]
        q = [0.3, 0.6, 0.7, 0.5]
        [path]
        type = "line"
        displacement = [-0.25, 0.1]
        duration = 1.5
        """))
    return scenario


def _compare_with_mujoco(robot, seed):
    pm = build_pinocchio(robot)
    mm = build_mujoco(robot, 1e-3)
    site = mujoco.mj_name2id(mm.model, mujoco.mjtObj.mjOBJ_SITE, robot.tip_frame)
    nv = robot.nv
    for x in random_states(robot, 10, seed=seed):
        M, nle, Jt, _, tip = pinocchio_terms(x, pm)[:5]
        M_mj, bias_mj = mass_and_bias(mm, x)
        jacp = np.zeros((3, nv))
        mujoco.mj_jacSite(mm.model, mm.data, jacp, None, site)
        np.testing.assert_allclose(M, M_mj, rtol=0, atol=1e-9)
        np.testing.assert_allclose(nle, bias_mj, rtol=0, atol=1e-9)
        np.testing.assert_allclose(Jt[:3], jacp[: robot.m], rtol=0, atol=1e-9)
        np.testing.assert_allclose(tip[:3], mm.data.site_xpos[site][: robot.m], rtol=0, atol=1e-9)
        # springs and dampers: MuJoCo's passive force is the robot's -K_b xi - D_b vb, -D_m dq
        k = robot.k
        passive = -np.concatenate([robot.K_b @ x[:k] + robot.D_b @ x[nv:nv + k], robot.D_m * x[nv + k:]])
        np.testing.assert_allclose(mm.data.qfrc_passive, passive, rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", SHIPPED_URDF_ROBOTS)
def test_shipped_urdf_dynamics_match_mujoco(name):
    _compare_with_mujoco(load_robot(name), seed=11)


def test_user_urdf_dynamics_match_mujoco(tmp_path):
    write_user_robot(tmp_path)
    _compare_with_mujoco(load_robot_toml(tmp_path / "my_robot.toml"), seed=12)


def test_shipped_spatial_example_is_a_7_joint_arm_on_a_4_direction_mount():
    robot = load_scenario("flex7-line").robot
    assert (robot.n, robot.k, robot.m) == (7, 4, 3)
    # the mount translates in x, y (the deflection metric) and tilts about x, y
    centre, inner, outer = reach_of(robot)
    assert centre[2] > 0 and inner == 0 and 1.0 < outer < 1.5


def _run(tmp_path, scenario, *extra):
    out = tmp_path / ("out" + "-".join(extra).replace("-", ""))
    code = cli.main(["run", str(scenario), "--no-plots", "--out", str(out), *extra])
    return code, json.loads((out / "summary.json").read_text()) if code in (0, 3) else None


def test_user_robot_with_k_below_n_minus_m_runs_on_both_plants(tmp_path):
    """k = 1 < n - m = 2: the generalised vibration term (least squares in the null space of J) runs and tracks."""
    scenario = write_user_robot(tmp_path)
    code_p, pin_summary = _run(tmp_path, scenario)
    code_m, mj_summary = _run(tmp_path, scenario, "--plant", "mujoco")
    assert code_p == code_m == 0
    for s in (pin_summary, mj_summary):
        assert s["completed"] and s["max_tip_error_m"] < 1e-3
    assert mj_summary["peak_base_deflection_m"] == pytest.approx(pin_summary["peak_base_deflection_m"], rel=0.01)


def test_user_robot_with_full_stiffness_matrix(tmp_path):
    """Rows of K_b in the [[base]] tables: the coupled spring acts in the Pinocchio plant; MuJoCo refuses it clearly."""
    urdf = user_urdf().replace(
        _joint("rail", "prismatic", "ground", "sled", axis="1 0 0"),
        _joint("rail", "prismatic", "ground", "carriage", axis="1 0 0") + _joint("rail_y", "prismatic", "carriage", "sled", axis="0 1 0"),
    ).replace('<link name="ground"/>', '<link name="ground"/>' + _link("carriage", 3.0, 0.0, 0.02))
    write_user_robot(tmp_path, urdf, base=[('"rail"', "[800.0, 100.0]", "1.0"), ('"rail_y"', "[100.0, 600.0]", "[0.0, 1.0]")])
    robot = load_robot_toml(tmp_path / "my_robot.toml")
    np.testing.assert_array_equal(robot.K_b, [[800.0, 100.0], [100.0, 600.0]])
    np.testing.assert_array_equal(robot.D_b, np.eye(2))
    with pytest.raises(FlexbaseError, match="plant: mujoco takes only diagonal"):
        build_mujoco(robot, 1e-3)


def _error(tmp_path, capsys, **kw) -> str:
    scenario = write_user_robot(tmp_path, **kw)
    assert cli.main(["run", str(scenario), "--no-plots", "--out", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    return err


@pytest.mark.parametrize("urdf_kw, kw, expected", [
    ({}, {"base": [('"rail_z"', "800.0", "1.0")]}, "base.joint: 'rail_z' is not a moving joint"),
    ({}, {"base": [('"elbow"', "800.0", "1.0")]}, "base.joint: the base joints must be the first joints from the URDF root"),
    ({}, {"tip_frame": '"pen"'}, "tip_frame: 'pen' is not a link"),
    ({}, {"tip_frame": '"forearm"'}, "tip_frame: 'forearm' is not beyond the last arm joint"),
    ({"extra": _joint("loop", "fixed", "hand", "upper_arm")}, {}, "^flexbase: error: urdf: link 'upper_arm' is the child of joints .* closed chain"),
    ({"extra": _link("camera") + _joint("pan", "revolute", "upper_arm", "camera")}, {}, "not a serial chain"),
    ({"drop_inertia": "forearm"}, {}, "zero or missing inertia"),
    ({}, {"task": '"position-3d"'}, "task: position-3d needs the tip to move in 3 directions"),
    ({}, {"task": '"pose"'}, "task: pose needs more than 6 arm joints"),
    ({}, {"base": [('"rail"', "[800.0, 1.0]", "1.0")]}, r"base\[0\].stiffness: must be a number or a list of 1 numbers"),
    ({}, {"base": [('"rail"', "-5.0", "1.0")]}, "base.stiffness: must be positive"),
    ({}, {"color": '"red"'}, "color: unknown key in robot file"),
])
def test_robots_that_do_not_fit_fail_with_one_line(tmp_path, capsys, urdf_kw, kw, expected):
    import re

    err = _error(tmp_path, capsys, urdf=user_urdf(**urdf_kw), **kw)
    assert re.search(expected, err), err


def test_path_beyond_the_urdf_arm_reach_is_refused(tmp_path, capsys):
    scenario = write_user_robot(tmp_path)
    scenario.write_text(scenario.read_text().replace("[-0.25, 0.1]", "[2.0, 0.0]"))
    assert cli.main(["run", str(scenario), "--no-plots", "--out", str(tmp_path / "far")]) == 2
    assert "path.displacement: the path leaves the reachable workspace" in capsys.readouterr().err


# --- the controllers for k != n - m, against least squares computed independently -------------------------

def _case(m, n, k, seed):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(m, n)), rng.normal(size=(k, n)), rng.normal(size=k), np.diag(rng.uniform(1, 3, k))


@pytest.mark.parametrize("m, n, k", [(2, 5, 1), (2, 5, 2), (3, 7, 2), (2, 4, 4), (3, 5, 3)])
def test_generalised_vibration_term_is_least_squares_in_the_null_space_of_J(m, n, k):
    J, H_bm, vb, G_b = _case(m, n, k, seed=m * 100 + n * 10 + k)
    params = (G_b, 1e12)
    L, r, det, b_b, on = get_controller("pinv-vs").resolve(J, H_bm, np.eye(n), vb, np.zeros(n), params)
    assert on and det > 0 and b_b == pytest.approx(1 / det)
    np.testing.assert_allclose(J @ L, np.eye(m), atol=1e-10)
    np.testing.assert_allclose(J @ r, 0, atol=1e-10)
    N = null_space(J)
    coef = np.linalg.lstsq(H_bm @ N, G_b @ vb, rcond=None)[0]  # minimum-norm least squares over null(J)
    np.testing.assert_allclose(r, N @ coef, atol=1e-9)
    # the volume of J_vs: product of its singular values
    assert det == pytest.approx(np.prod(np.linalg.svd(np.vstack([J, H_bm]), compute_uv=False)), rel=1e-9)
    # extended-jacobian: tip exact, and where k < n - m the vibration constraint is met exactly as well
    L_e, r_e = get_controller("extended-jacobian").resolve(J, H_bm, np.eye(n), vb, np.zeros(n), params)[:2]
    np.testing.assert_allclose(J @ L_e, np.eye(m), atol=1e-10)
    np.testing.assert_allclose(r_e, r, atol=1e-9)
    if k < n - m:
        np.testing.assert_allclose(H_bm @ L_e, 0, atol=1e-9)
        np.testing.assert_allclose(H_bm @ r, G_b @ vb, atol=1e-9)


def test_generalised_vibration_term_switches_off_near_a_rank_loss():
    """H_bm in the row space of J: no null-space motion reacts on the base, vol(J_vs) = 0, the term is off."""
    J, _, vb, G_b = _case(2, 5, 1, seed=3)
    H_bm = np.array([[1.0, -2.0]]) @ J
    L, r, det, b_b, on = get_controller("pinv-vs").resolve(J, H_bm, np.eye(5), vb, np.zeros(5), (G_b, 1e4))
    assert not on and b_b == 0.0 and abs(det) < 1e-6
    np.testing.assert_array_equal(r, 0.0)
