"""URDF robots: Pinocchio against MuJoCo built from the same URDF, user robots that fit and ones that do not."""

import json
import os
import re
import textwrap

import mujoco
import numpy as np
import pytest
from conftest import random_states, resolve, write_flex7_pose
from scipy.linalg import null_space
from scipy.spatial.transform import Rotation

from flexbase import cli
from flexbase.dynamics.pinocchio import build_pinocchio, pinocchio_terms
from flexbase.errors import FlexbaseError
from flexbase.loop.scenario import builtin_scenarios, load_scenario
from flexbase.plants.mujoco_model import build_mujoco, mass_and_bias
from flexbase.robots.reach import reach_of
from flexbase.robots.schema import load_robot, load_robot_toml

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


def user_urdf(drop_inertia=None, extra="", elbow_axis="0 0 1"):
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
    joints += [_joint(n, kind, p, c, xyz, elbow_axis if n == "elbow" else "0 0 1") for n, kind, p, c, xyz in chain]
    joints.append(_joint("pen_mount", "fixed", "finger_link", "pen_tip", "0.15 0 0"))
    links["pen_tip"] = '<link name="pen_tip"/>'
    return f'<robot name="my_arm">{"".join(links.values())}{"".join(joints)}{extra}</robot>'


def write_user_robot(folder, urdf=None, base=None, urdf_key='"my_arm.urdf"', **keys):
    """Robot TOML + URDF + scenario TOML in ``folder``; returns the scenario path."""
    (folder / "my_arm.urdf").write_text(urdf or user_urdf())
    top = {"urdf": urdf_key, "tip_frame": '"pen_tip"', "task": '"position-2d"', "joint_damping": "0.05"}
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
    """M, bias forces, tip, its Jacobian (angular rows too for the pose task), arm CoM and passive forces vs MuJoCo."""
    pm = build_pinocchio(robot)
    mm = build_mujoco(robot, 1e-3)
    site = mujoco.mj_name2id(mm.model, mujoco.mjtObj.mjOBJ_SITE, robot.tip_frame)
    arm_body = mm.model.jnt_bodyid[robot.k]  # the body the first arm joint moves: its subtree is the arm
    nv = robot.nv
    c = min(robot.m, 3)
    for x in random_states(robot, 10, seed=seed):
        M, nle, Jt, _, tip, com = pinocchio_terms(x, pm)[:6]
        M_mj, bias_mj = mass_and_bias(mm, x)
        jacp, jacr = np.zeros((3, nv)), np.zeros((3, nv))
        mujoco.mj_jacSite(mm.model, mm.data, jacp, jacr, site)
        np.testing.assert_allclose(M, M_mj, rtol=0, atol=1e-9)
        np.testing.assert_allclose(nle, bias_mj, rtol=0, atol=1e-9)
        np.testing.assert_allclose(Jt[:c], jacp[:c], rtol=0, atol=1e-9)
        np.testing.assert_allclose(tip[:c], mm.data.site_xpos[site][:c], rtol=0, atol=1e-9)
        np.testing.assert_allclose(com, mm.data.subtree_com[arm_body], rtol=0, atol=1e-9)
        if robot.m == 6:  # angular velocity rows; orientation relative to pm.R0 = I
            np.testing.assert_allclose(Jt[3:], jacr, rtol=0, atol=1e-9)
            R = Rotation.from_rotvec(tip[3:]).as_matrix()
            np.testing.assert_allclose(R, mm.data.site_xmat[site].reshape(3, 3), rtol=0, atol=1e-9)
        # springs and dampers: MuJoCo's passive force is the robot's -K_b xi - D_b vb, -D_m dq
        k = robot.k
        passive = -np.concatenate([robot.K_b @ x[:k] + robot.D_b @ x[nv:nv + k], robot.D_m * x[nv + k:]])
        np.testing.assert_allclose(mm.data.qfrc_passive, passive, rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", SHIPPED_URDF_ROBOTS + ["planar-4r-xy"])
def test_shipped_robot_dynamics_match_mujoco(name):
    _compare_with_mujoco(load_robot(name), seed=11)


@pytest.mark.parametrize("tip_frame", ["tool", "joint_7", "tool_joint"])
def test_pose_task_terms_match_mujoco_for_a_link_and_for_joint_frames(tmp_path, tip_frame):
    """The tip may be a link or a frame Pinocchio makes of the URDF (a moving or a fixed joint)."""
    _compare_with_mujoco(load_robot_toml(write_flex7_pose(tmp_path, tip_frame)), seed=13)


def _terms_along(pm, x, a, h):
    """pinocchio_terms at q + h v + h^2 a / 2, v + h a: the state after h [s] of constant acceleration a."""
    nv = len(a)
    q, v = x[:nv], x[nv:]
    return pinocchio_terms(np.concatenate([q + h * v + 0.5 * h * h * a, v + h * a]), pm)


@pytest.mark.parametrize("robot_of", [lambda tmp: load_robot(SHIPPED_URDF_ROBOTS[0]),
                                      lambda tmp: load_robot_toml(write_flex7_pose(tmp))], ids=["flex7", "flex7-pose"])
def test_arm_com_and_tip_rates_match_finite_differences(tmp_path, robot_of):
    """Jc v = d com/dt and Jc a + Jcdv = d^2 com/dt^2; Jt v = d tip/dt and Jt a + Jtdv = d(Jt v)/dt (angular rows
    too)."""
    robot = robot_of(tmp_path)
    pm = build_pinocchio(robot)
    rng = np.random.default_rng(14)
    h = 1e-4
    for x in random_states(robot, 4, seed=15):
        a = rng.normal(0.0, 2.0, robot.nv)
        before, now, after = (_terms_along(pm, x, a, s * h) for s in (-1.0, 0.0, 1.0))
        M, nle, Jt, Jtdv, tip, com, Jc, Jcdv = now
        v = x[robot.nv:]
        np.testing.assert_allclose(Jc @ v, (after[5] - before[5]) / (2 * h), rtol=0, atol=1e-7)
        np.testing.assert_allclose(Jc @ a + Jcdv, (after[5] - 2 * com + before[5]) / h**2, rtol=0, atol=1e-5)
        np.testing.assert_allclose(Jt[:3] @ v, (after[4][:3] - before[4][:3]) / (2 * h), rtol=0, atol=1e-7)
        tip_rate = lambda terms, s, v=v, a=a: terms[2] @ (v + s * h * a)  # noqa: E731
        np.testing.assert_allclose(
            Jt @ a + Jtdv, (tip_rate(after, 1.0) - tip_rate(before, -1.0)) / (2 * h), rtol=0, atol=1e-6
        )


def test_user_urdf_dynamics_match_mujoco(tmp_path):
    write_user_robot(tmp_path)
    _compare_with_mujoco(load_robot_toml(tmp_path / "my_robot.toml"), seed=12)


def test_shipped_spatial_example_is_a_7_joint_arm_on_a_4_direction_mount():
    robot = load_scenario("flex7-line").robot
    assert (robot.n, robot.k, robot.m) == (7, 4, 3)
    # the mount translates in x, y (the deflection metric) and tilts about x, y
    centre, inner, outer = reach_of(robot)
    assert centre[2] > 0 and inner == 0 and 1.0 < outer < 1.5


def test_reach_is_the_chains_analytic_reach(tmp_path):
    """A 3R arm, its elbow limited to [0.5, 2.5] rad, the tip 0.1 m off the joints' plane: the farthest tip has the
    least elbow bend and the last link along the rest, |tip - joint 1| = hypot(|(0.4, 0) + 0.3 (cos 0.5, sin 0.5)|
    + 0.2, 0.1) (law of cosines), below the sum of the offsets 0.4 + 0.3 + |(0.2, 0.1)| that bounded it before."""
    elbow = _joint("elbow", "revolute", "upper", "fore", "0.4 0 0").replace('lower="-3" upper="3"',
                                                                             'lower="0.5" upper="2.5"')
    urdf = ('<robot name="three">' + '<link name="ground"/>' + "".join(_link(n) for n in ("upper", "fore", "hand"))
            + '<link name="pen"/>' + _joint("shoulder", "revolute", "ground", "upper") + elbow
            + _joint("wrist", "revolute", "fore", "hand", "0.3 0 0") + _joint("pen_fix", "fixed", "hand", "pen",
                                                                              "0.2 0 0.1") + "</robot>")
    (tmp_path / "three.urdf").write_text(urdf)
    (tmp_path / "three.toml").write_text('urdf = "three.urdf"\ntip_frame = "pen"\ntask = "position-2d"\n[mount]\n'
                                         'axes = ["x"]\nmass = 5.0\ninertia = [0.1, 0.1, 0.1]\n'
                                         'stiffness = [500.0]\ndamping = [1.0]\n')
    centre, inner, outer = reach_of(load_robot_toml(tmp_path / "three.toml"))
    assert np.allclose(centre, 0) and inner == 0
    assert outer == pytest.approx(np.hypot(np.sqrt(0.16 + 0.09 + 0.24 * np.cos(0.5)) + 0.2, 0.1), rel=1e-6)
    assert outer < 0.4 + 0.3 + np.hypot(0.2, 0.1) - 0.02


def _ur5(folder, z_stiffness=8000.0):
    """A UR5 (example-robot-data) on a mount translating in x, y, z, gravity on; returns the robot TOML."""
    path = folder / "ur5.toml"
    path.write_text('urdf = "example-robot-data:ur5"\ntip_frame = "tool0"\ntask = "position-3d"\n'
                    'gravity = [0.0, 0.0, -9.81]\n[mount]\naxes = ["x", "y", "z"]\nmass = 12.0\n'
                    f'inertia = [0.3, 0.3, 0.5]\nstiffness = [8000.0, 8000.0, {z_stiffness}]\n'
                    'damping = [5.0, 5.0, 5.0]\n')
    return path


def test_ur5_reach_bounds_every_sampled_tip(tmp_path):
    """The UR5's reach against 20,000 seeded configurations in MuJoCo (an FK of its own, from the same URDF): none
    reaches farther, the farthest within 1 cm; far below the 1.24 m sum of offsets the reach was before."""
    robot = load_robot_toml(_ur5(tmp_path))
    centre, _, outer = reach_of(robot)
    mm = build_mujoco(robot, 1e-3)
    site = mujoco.mj_name2id(mm.model, mujoco.mjtObj.mjOBJ_SITE, robot.tip_frame)
    far = 0.0
    for q in np.random.default_rng(7).uniform(-np.pi, np.pi, (20000, robot.n)):  # the UR5's limits are +-2 pi
        mm.data.qpos[:] = np.concatenate([np.zeros(robot.k), q])
        mujoco.mj_kinematics(mm.model, mm.data)
        far = max(far, float(np.linalg.norm(mm.data.site_xpos[site] - centre)))
    assert far <= outer + 1e-9 and outer - far < 0.01
    assert 0.9 < outer < 1.0


def test_a_sag_out_of_reach_is_blamed_on_the_mount(tmp_path, capsys):
    """A z spring of 300 N/m sags the UR5 and its 12 kg platform by (m g / k, the whole weight on one linear spring)
    about 1.08 m: the start tip leaves the reach about the arm's first joint at rest; the line says so and names the
    mount's stiffness, not the path (which stays within reach of the sagged arm)."""
    _ur5(tmp_path, z_stiffness=300.0)
    (tmp_path / "s.toml").write_text('robot = "ur5.toml"\nsettle = 1.0\n[initial]\n'
                                     'q = [0.0, -0.3, 0.5, -1.8, -1.57, 0.0]\n[path]\ntype = "line"\n'
                                     'displacement = [0.0, 0.05, 0.0]\nduration = 0.9\n')
    robot = load_robot_toml(tmp_path / "ur5.toml")
    mass = sum(inertia.mass for inertia in build_pinocchio(robot).model.inertias)
    assert cli.main(["run", str(tmp_path / "s.toml"), "--no-plots", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("flexbase: error: mount.stiffness: ")
    assert f"{-mass * 9.81 / 300.0:.4f}]" in err and "300.0]" in err and "path" not in err
    assert not (tmp_path / "out").exists()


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
    urdf = (
        user_urdf()
        .replace(
            _joint("rail", "prismatic", "ground", "sled", axis="1 0 0"),
            _joint("rail", "prismatic", "ground", "carriage", axis="1 0 0")
            + _joint("rail_y", "prismatic", "carriage", "sled", axis="0 1 0"),
        )
        .replace('<link name="ground"/>', '<link name="ground"/>' + _link("carriage", 3.0, 0.0, 0.02))
    )
    write_user_robot(
        tmp_path, urdf, base=[('"rail"', "[800.0, 100.0]", "1.0"), ('"rail_y"', "[100.0, 600.0]", "[0.0, 1.0]")]
    )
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


@pytest.mark.parametrize(
    "urdf_kw, kw, expected",
    [
        ({}, {"base": [('"rail_z"', "800.0", "1.0")]}, "base.joint: 'rail_z' is not a moving joint"),
        (
            {},
            {"base": [('"elbow"', "800.0", "1.0")]},
            "base.joint: the base joints must be the first joints from the URDF root",
        ),
        (
            {},
            {"tip_frame": '"pen"'},
            "tip_frame: 'pen' is not a link or joint of my_arm.urdf; allowed: ground, sled, .*, pen_tip, rail, .*, "
            "pen_mount$",
        ),
        (
            {},
            {"tip_frame": '"forearm"'},
            r"task: position-2d needs more than 2 arm joints .* tip_frame 'forearm'\) are 2: shoulder_yaw, elbow$",
        ),
        (
            {"extra": _joint("loop", "fixed", "hand", "upper_arm")},
            {},
            "^flexbase: error: urdf: link 'upper_arm' is the child of joints .* closed chain",
        ),
        ({"drop_inertia": "forearm"}, {}, "zero or missing inertia"),
        (
            {"extra": _link("camera") + _joint("float", "floating", "pen_tip", "camera")},
            {},
            "urdf: joint 'float' has type 'floating'; allowed: revolute, continuous, prismatic, fixed",
        ),
        (
            {"extra": _link("camera") + _joint("slide", "planar", "pen_tip", "camera")},
            {},
            "urdf: joint 'slide' has type 'planar'; allowed: ",
        ),
        (
            {"elbow_axis": "0 0 0"},
            {},
            "urdf: joint 'elbow' has axis xyz='0 0 0'; allowed: three finite numbers, not all zero",
        ),
        ({}, {"task": '"position-3d"'}, "task: position-3d needs the tip to move in 3 directions"),
        ({}, {"task": '"pose"'}, "task: pose needs more than 6 arm joints"),
        (
            {},
            {"base": [('"rail"', "[800.0, 1.0]", "1.0")]},
            r"base\[0\].stiffness: must be a number or a list of 1 numbers",
        ),
        ({}, {"base": [('"rail"', "-5.0", "1.0")]}, "base.stiffness: must be positive"),
        ({}, {"color": '"red"'}, "color: unknown key in robot file"),
    ],
)
def test_robots_that_do_not_fit_fail_with_one_line(tmp_path, capsys, urdf_kw, kw, expected):
    err = _error(tmp_path, capsys, urdf=user_urdf(**urdf_kw), **kw)
    assert re.search(expected, err), err


def test_urdf_that_is_a_folder_is_a_one_line_error(tmp_path, capsys):
    err = _error(tmp_path, capsys, urdf_key='"."')
    assert re.search("^flexbase: error: urdf: .* is a folder; allowed: a URDF file$", err), err


def test_unreadable_urdf_is_a_one_line_error(tmp_path, capsys):
    if os.geteuid() == 0:
        pytest.skip("root reads files without read permission")
    scenario = write_user_robot(tmp_path)
    (tmp_path / "my_arm.urdf").chmod(0)
    assert cli.main(["run", str(scenario), "--no-plots", "--out", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and re.search("urdf: cannot read .*my_arm.urdf: Permission denied", err), err


def test_joint_damping_defaults_to_the_spec_value(tmp_path):
    """SPEC section 6: joint_damping = 0.05 N m s/rad when the robot TOML leaves it out."""
    write_user_robot(tmp_path)
    toml = tmp_path / "my_robot.toml"
    toml.write_text(
        "".join(line + "\n" for line in toml.read_text().splitlines() if not line.startswith("joint_damping"))
    )
    np.testing.assert_array_equal(load_robot_toml(toml).D_m, np.full(4, 0.05))
    mm = build_mujoco(load_robot_toml(toml), 1e-3)
    np.testing.assert_array_equal(mm.model.dof_damping[1:], np.full(4, 0.05))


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
    L, r, det, b_b, on = resolve("pinv-vs", J, H_bm, np.eye(n), vb, np.zeros(n), params)
    assert on and det > 0 and b_b == pytest.approx(1 / det)
    np.testing.assert_allclose(J @ L, np.eye(m), atol=1e-10)
    np.testing.assert_allclose(J @ r, 0, atol=1e-10)
    N = null_space(J)
    coef = np.linalg.lstsq(H_bm @ N, G_b @ vb, rcond=None)[0]  # minimum-norm least squares over null(J)
    np.testing.assert_allclose(r, N @ coef, atol=1e-9)
    # the volume of J_vs: product of its singular values
    assert det == pytest.approx(np.prod(np.linalg.svd(np.vstack([J, H_bm]), compute_uv=False)), rel=1e-9)
    # extended-jacobian: tip exact, and where k < n - m the vibration constraint is met exactly as well
    L_e, r_e = resolve("extended-jacobian", J, H_bm, np.eye(n), vb, np.zeros(n), params)[:2]
    np.testing.assert_allclose(J @ L_e, np.eye(m), atol=1e-10)
    np.testing.assert_allclose(r_e, r, atol=1e-9)
    if k < n - m:
        np.testing.assert_allclose(H_bm @ L_e, 0, atol=1e-9)
        np.testing.assert_allclose(H_bm @ r, G_b @ vb, atol=1e-9)


def test_generalised_vibration_term_switches_off_near_a_rank_loss():
    """H_bm in the row space of J: no null-space motion reacts on the base, vol(J_vs) = 0, the term is off."""
    J, _, vb, G_b = _case(2, 5, 1, seed=3)
    H_bm = np.array([[1.0, -2.0]]) @ J
    L, r, det, b_b, on = resolve("pinv-vs", J, H_bm, np.eye(5), vb, np.zeros(5), (G_b, 1e4))
    assert not on and b_b == 0.0 and abs(det) < 1e-6
    np.testing.assert_array_equal(r, 0.0)
