"""Real robots as they come (issue 8): unmodified example-robot-data URDFs on a declared [mount], locked grippers,
gravity with the base started at its static equilibrium; both plants."""

import functools
import json
import re
import textwrap
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from conftest import random_states

from flexbase import cli
from flexbase.dynamics.pinocchio import base_equilibrium, build_pinocchio, pinocchio_terms
from flexbase.errors import FlexbaseError
from flexbase.loop.scenario import load_scenario
from flexbase.loop.simulate import simulate
from flexbase.plants.mujoco_model import build_mujoco, mass_and_bias
from flexbase.robots.schema import example_robot_data_urdf, load_robot_toml

PANDA = example_robot_data_urdf("panda")
REAL_SCENARIOS = ["panda-mount-line", "xarm7-mount-line"]
PANDA_Q0 = [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398]


def write_panda(folder, mount=None, lock="panda_finger_joint1 = 0.02", extra="", urdf='"example-robot-data:panda"',
                gravity="[0.0, 0.0, -9.81]"):
    """A robot TOML of the unmodified Panda on a [mount] (default: x, z, ry with a coupled stiffness); returns its
    path."""
    mount = (
        mount
        if mount is not None
        else textwrap.dedent("""\
        axes = ["x", "rz", "z", "ry"]
        mass = 12.0
        inertia = [[0.3, 0.01, 0.0], [0.01, 0.4, 0.02], [0.0, 0.02, 0.5]]
        stiffness = [[8000.0, 100.0, 0.0, 0.0], [100.0, 3000.0, 0.0, 0.0],
                     [0.0, 0.0, 9000.0, 0.0], [0.0, 0.0, 0.0, 2500.0]]
        damping = [5.0, 1.0, 5.0, 1.0]
        origin = [0.1, -0.2, 0.3, 0.1, -0.2, 0.3]
        """)
    )
    text = (f'urdf = {urdf}\ntip_frame = "panda_hand_tcp"\ntask = "position-3d"\ngravity = {gravity}\n{extra}'
            f"[mount]\n{mount}\n[lock]\n{lock}\n")
    path = folder / "panda.toml"
    path.write_text(text)
    return path


def write_scenario(folder, robot_file, displacement="[0.1, -0.1, 0.05]", duration=0.5, settle=0.3, extra=""):
    path = folder / "scenario.toml"
    path.write_text(
        f'# test\nrobot = "{robot_file.name}"\ncontroller = "pinv"\nsettle = {settle}\n'
        f'[initial]\nq = {PANDA_Q0}\n{extra}[path]\ntype = "line"\ndisplacement = {displacement}\nduration = '
        f'{duration}\n'
    )
    return path


def panda_with_hand_written_mount(folder):
    """The same mount as :func:`write_panda`'s, written by hand as URDF joints under the Panda's root, as a [[base]]
    robot."""
    root = ET.parse(PANDA).getroot()
    chain = """
      <link name="hw_world"/>
      <joint name="hw_x" type="prismatic"><parent link="hw_world"/><child link="hw_1"/>
        <origin xyz="0.1 -0.2 0.3" rpy="0.1 -0.2 0.3"/><axis xyz="1 0 0"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <link name="hw_1"/>
      <joint name="hw_rz" type="continuous"><parent link="hw_1"/><child link="hw_2"/><axis xyz="0 0 1"/></joint>
      <link name="hw_2"/>
      <joint name="hw_z" type="prismatic"><parent link="hw_2"/><child link="hw_3"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <link name="hw_3"/>
      <joint name="hw_ry" type="revolute"><parent link="hw_3"/><child link="hw_platform"/><axis xyz="0 1 0"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <link name="hw_platform"><inertial><origin xyz="0 0 0"/><mass value="12.0"/>
        <inertia ixx="0.3" ixy="0.01" ixz="0.0" iyy="0.4" iyz="0.02" izz="0.5"/></inertial></link>
      <joint name="hw_fix" type="fixed"><parent link="hw_platform"/><child link="panda_link0"/></joint>
    """
    for el in ET.fromstring(f"<robot>{chain}</robot>"):
        root.append(el)
    (folder / "panda_on_mount.urdf").write_text(ET.tostring(root, encoding="unicode"))
    rows = (
        "[8000.0, 100.0, 0.0, 0.0]",
        "[100.0, 3000.0, 0.0, 0.0]",
        "[0.0, 0.0, 9000.0, 0.0]",
        "[0.0, 0.0, 0.0, 2500.0]",
    )
    text = (
        'urdf = "panda_on_mount.urdf"\ntip_frame = "panda_hand_tcp"\ntask = "position-3d"\ngravity = [0.0, 0.0, '
        '-9.81]\n'
        + "".join(
            f'[[base]]\njoint = "hw_{j}"\nstiffness = {row}\ndamping = {d}\n'
            for j, row, d in zip(("x", "rz", "z", "ry"), rows, (5.0, 1.0, 5.0, 1.0))
        )
        + "[lock]\npanda_finger_joint1 = 0.02\n"
    )
    path = folder / "panda_hw.toml"
    path.write_text(text)
    return path


# --- 1. the declared mount -------------------------------------------------------------------------------------

def test_mount_is_exactly_the_same_chain_written_as_urdf_joints(tmp_path):
    """Same M, nle, tip Jacobian to 1e-12 at random states, and the same run on the pinocchio plant."""
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    mount = load_robot_toml(write_panda(tmp_path / "a"))
    hand = load_robot_toml(panda_with_hand_written_mount(tmp_path / "b"))
    assert mount.base_joints == ("mount_x", "mount_rz", "mount_z", "mount_ry") and (mount.k, mount.n) == (
        hand.k,
        hand.n,
    ) == (4, 7)
    np.testing.assert_array_equal(mount.K_b, hand.K_b)
    pm, ph = build_pinocchio(mount), build_pinocchio(hand)
    kinds = [pm.model.joints[j].shortname() for j in range(1, 5)]
    assert kinds == ["JointModelPX", "JointModelRZ", "JointModelPZ", "JointModelRY"]
    for x in random_states(mount, 6, seed=3):
        a, b = pinocchio_terms(x, pm), pinocchio_terms(x, ph)
        for name in ("M", "nle", "Jt", "Jtdv", "tip", "com", "Jc"):
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-12, err_msg=name)
    runs = []
    for folder, robot_file in ((tmp_path / "a", "panda.toml"), (tmp_path / "b", "panda_hw.toml")):
        runs.append(simulate(load_scenario(write_scenario(folder, folder / robot_file, duration=0.3, settle=0.0))))
    assert runs[0].completed and runs[1].completed
    for name in ("xi", "q", "tau", "tip"):
        np.testing.assert_allclose(getattr(runs[0], name), getattr(runs[1], name), rtol=0, atol=1e-9, err_msg=name)


def test_mount_with_origin_full_inertia_and_rotations_matches_mujoco(tmp_path):
    """The generated chain as MuJoCo builds it (one platform body with k joints) against Pinocchio's (k bodies)."""
    text = (
        write_panda(tmp_path)
        .read_text()
        .replace(
            "stiffness = [[8000.0, 100.0, 0.0, 0.0], [100.0, 3000.0, 0.0, 0.0]",
            "stiffness = [[8000.0, 0.0, 0.0, 0.0], [0.0, 3000.0, 0.0, 0.0]",
        )
    )
    (tmp_path / "panda.toml").write_text(text)
    robot = load_robot_toml(tmp_path / "panda.toml")
    pm, mm = build_pinocchio(robot), build_mujoco(robot, 1e-3)
    site = mujoco.mj_name2id(mm.model, mujoco.mjtObj.mjOBJ_SITE, robot.tip_frame)
    for x in random_states(robot, 6, seed=4):
        terms = pinocchio_terms(x, pm)
        M, bias = mass_and_bias(mm, x)
        np.testing.assert_allclose(terms.M, M, rtol=0, atol=1e-9)
        np.testing.assert_allclose(terms.nle, bias, rtol=0, atol=1e-9)
        np.testing.assert_allclose(terms.tip, mm.data.site_xpos[site], rtol=0, atol=1e-12)


def test_coupled_mount_stiffness_is_refused_by_mujoco(tmp_path):
    robot = load_robot_toml(write_panda(tmp_path))
    with pytest.raises(FlexbaseError, match="plant: mujoco takes only diagonal"):
        build_mujoco(robot, 1e-3)


# --- 2. arm joints and locked joints -------------------------------------------------------------------------

def test_locked_fingers_are_pinocchio_reduced_model(tmp_path):
    """The arm block of M, nle (gravity on) and the tip against pin.buildReducedModel of the original Panda URDF."""
    robot = load_robot_toml(write_panda(tmp_path, mount='axes = ["x"]\nmass = 5.0\ninertia = [0.1, 0.1, 0.1]\n'
                                                        "stiffness = 1000.0\ndamping = 1.0\n"))
    assert robot.locked == {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.0}
    full = pin.buildModelFromUrdf(str(PANDA))
    q_ref = pin.neutral(full)
    q_ref[full.joints[full.getJointId("panda_finger_joint1")].idx_q] = 0.02
    reduced = pin.buildReducedModel(full, [full.getJointId(j) for j in robot.locked], q_ref)
    reduced.gravity.linear = robot.gravity
    data = reduced.createData()
    tip = reduced.getFrameId("panda_hand_tcp")
    pm = build_pinocchio(robot)
    for x in random_states(robot, 5, seed=5):
        x[0] = 0.0  # the mount at rest: the arm's terms are the fixed-base ones
        x[robot.nv] = 0.0
        q, v = x[1:robot.nv], x[robot.nv + 1:]
        terms = pinocchio_terms(x, pm)
        M = pin.crba(reduced, data, q)
        np.testing.assert_allclose(terms.M[1:, 1:], np.triu(M) + np.triu(M, 1).T, rtol=0, atol=1e-12)
        np.testing.assert_allclose(terms.nle[1:], pin.nonLinearEffects(reduced, data, q, v), rtol=0, atol=1e-11)
        pin.framesForwardKinematics(reduced, data, q)
        np.testing.assert_allclose(terms.tip, data.oMf[tip].translation, rtol=0, atol=1e-12)


def test_every_moving_joint_off_the_tip_path_is_locked_at_lock_else_zero_else_nearest_limit(tmp_path):
    """A head (limits exclude 0), a sensor arm (two joints) and a finger on a small arm: all locked, the chain is
    serial."""

    def link(name):
        return (f'<link name="{name}"><inertial><origin xyz="0.1 0 0"/><mass value="1"/>'
                f'<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>')

    def joint(name, parent, child, kind="revolute", lower=-3.0, upper=3.0, xyz="0.3 0 0", axis="0 0 1"):
        return (
            f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}"/><axis xyz="{axis}"/><limit lower="{lower}" upper="{upper}" effort="1" '
            'velocity="1"/></joint>'
        )

    chain = [("j1", "base", "l1"), ("j2", "l1", "l2"), ("j3", "l2", "l3"), ("j4", "l3", "l4")]
    urdf = (
        "<robot name='r'>"
        + link("base")
        + "".join(link(c) for _, _, c in chain)
        + link("head")
        + link("s1")
        + link("s2")
        + link("finger")
        + "".join(joint(*c) for c in chain)
        + joint("head_pan", "base", "head", lower=0.2, upper=1.0)
        + joint("sensor_1", "l1", "s1")
        + joint("sensor_2", "s1", "s2", kind="prismatic", lower=-0.1, upper=-0.05)
        + joint("finger", "l4", "finger", kind="continuous")
        + "</robot>"
    )
    (tmp_path / "r.urdf").write_text(urdf)
    (tmp_path / "r.toml").write_text('urdf = "r.urdf"\ntip_frame = "l4"\ntask = "position-2d"\n'
                                     '[mount]\naxes = ["x", "y"]\nmass = 3.0\ninertia = [0.1, 0.1, 0.1]\n'
                                     "stiffness = [500.0, 600.0]\ndamping = [1.0, 1.0]\n[lock]\nsensor_1 = 0.7\n")
    robot = load_robot_toml(tmp_path / "r.toml")
    assert robot.locked == {"head_pan": 0.2, "sensor_1": 0.7, "sensor_2": -0.05, "finger": 0.0}
    assert robot.n == 4
    # the locked head's link sits where the unlocked joint at 0.2 rad puts it (Pinocchio of the original URDF)
    full = pin.buildModelFromXML(urdf)
    q = pin.neutral(full)
    for name in ("head_pan", "sensor_1", "sensor_2"):  # the continuous finger at 0 is the neutral (cos, sin) = (1, 0)
        q[full.joints[full.getJointId(name)].idx_q] = robot.locked[name]
    data = full.createData()
    pin.framesForwardKinematics(full, data, q)
    pm = build_pinocchio(robot)
    pin.framesForwardKinematics(pm.model, pm.data, np.zeros(pm.model.nq))
    for frame in ("head", "s2", "finger"):
        body = pin.FrameType.BODY
        np.testing.assert_allclose(pm.data.oMf[pm.model.getFrameId(frame, body)].homogeneous,
                                   data.oMf[full.getFrameId(frame, body)].homogeneous, rtol=0, atol=1e-12)


def test_run_prints_the_locked_joints_once_and_writes_them_to_the_summary(tmp_path, capsys):
    scenario = write_scenario(
        tmp_path,
        write_panda(tmp_path, lock="panda_finger_joint1 = 0.03"),
        displacement="[0.02, 0.0, 0.0]",
        duration=0.2,
        settle=0.0,
    )
    assert cli.main(["run", str(scenario), "--no-plots", "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert out.count("locked joints") == 1 and "panda_finger_joint1 = 0.03" in out
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["locked_joints"] == {"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.0}


# --- 3. example-robot-data robots ------------------------------------------------------------------------------

def test_example_robot_data_name_is_the_loaders_urdf():
    import example_robot_data as erd

    for name in ("panda", "xarm7"):
        loader = erd.ROBOTS[name]
        assert example_robot_data_urdf(name).name == loader.urdf_filename
        model = pin.buildModelFromUrdf(str(example_robot_data_urdf(name)))
        assert model.nq == {"panda": 9, "xarm7": 7}[name]


def test_shipped_real_robots_are_presets_by_name():
    presets = {p["name"] for p in cli.catalogue()["presets"]}
    assert {"panda-mount", "xarm7-mount", "paper-3r"} <= presets
    from flexbase.robots.schema import load_robot

    panda = load_robot("panda-mount")
    assert panda.urdf == PANDA and panda.mount.axes == ("x", "y", "z", "ry") and set(panda.locked) == {
        "panda_finger_joint1", "panda_finger_joint2"}


@functools.cache
def runs_of(name):
    """A shipped real-robot scenario and its runs on both plants (once per test session)."""
    scenario = load_scenario(name)
    return scenario, {plant: simulate(scenario.replace(plant=plant)) for plant in ("pinocchio", "mujoco")}


@pytest.fixture(params=REAL_SCENARIOS)
def real_runs(request):
    return runs_of(request.param)


def test_shipped_real_robot_completes_with_pinv_on_both_plants_and_the_plants_agree(real_runs):
    scenario, results = real_runs
    assert scenario.controller == "pinv" and scenario.robot.n == 7 and np.any(scenario.robot.gravity)
    summaries = {plant: r.summary() for plant, r in results.items()}
    for s in summaries.values():
        assert s["completed"], s["message"]
        assert s["max_tip_error_m"] < 1e-3
    for key in ("peak_base_vibration_m", "residual_base_vibration_m"):
        assert summaries["mujoco"][key] == pytest.approx(summaries["pinocchio"][key], rel=0.01), key


def test_vibration_metrics_are_the_deflection_about_the_equilibrium(real_runs):
    """Recomputed from the time series: the translational (prismatic) part of xi - xi_eq."""
    scenario, results = real_runs
    result = results["pinocchio"]
    summary = result.summary()
    prismatic = np.array([a in ("x", "y", "z") for a in scenario.robot.mount.axes])
    vib = np.linalg.norm((result.xi - scenario.xi_eq)[:, prismatic], axis=1)
    assert summary["base_equilibrium"] == pytest.approx(scenario.xi_eq.tolist(), abs=0)
    assert summary["peak_base_vibration_m"] == pytest.approx(vib.max(), rel=1e-12)
    assert summary["residual_base_vibration_m"] == pytest.approx(vib[result.t >= result.t[-1] - 1.0].max(), rel=1e-12)


# --- 4. gravity and equilibrium --------------------------------------------------------------------------------

@pytest.mark.parametrize("name", REAL_SCENARIOS)
def test_equilibrium_is_mujocos_static_equilibrium(name):
    """K_b xi_eq + MuJoCo's gravity force on the base rows = 0, arm at q0, everything at rest; and the start is
    there."""
    scenario = load_scenario(name)
    robot = scenario.robot
    mm = build_mujoco(robot, 1e-3)
    x = np.concatenate([scenario.xi_eq, scenario.q0, np.zeros(robot.nv)])
    _, bias = mass_and_bias(mm, x)
    gravity_load = np.linalg.norm(bias)
    assert gravity_load > 10.0  # the arm's weight acts on the mount
    np.testing.assert_allclose(robot.K_b @ scenario.xi_eq + bias[:robot.k], 0.0, rtol=0, atol=1e-10 * gravity_load)
    np.testing.assert_array_equal(scenario.xi0, scenario.xi_eq)


def test_panda_sags_on_its_vertical_spring_and_the_sag_is_not_vibration():
    scenario, results = runs_of("panda-mount-line")
    robot = scenario.robot
    weight = 9.81 * sum(i.mass for i in build_pinocchio(robot).model.inertias)
    z = robot.mount.axes.index("z")
    assert scenario.xi_eq[z] == pytest.approx(-weight / robot.K_b[z, z], rel=1e-9)  # a vertical spring carries it all
    summary = results["pinocchio"].summary()
    assert summary["peak_base_deflection_m"] > 0.03 > 0.002 > summary["peak_base_vibration_m"]


@pytest.mark.parametrize("plant", ["pinocchio", "mujoco"])
def test_zero_length_path_under_gravity_holds_still(plant):
    scenario = load_scenario("panda-mount-line").replace(
        displacement=np.zeros(3), duration=1.0, settle=0.0, plant=plant
    )
    result = simulate(scenario)
    assert result.completed and result.t[-1] == pytest.approx(1.0)
    assert np.abs(result.xi - scenario.xi_eq).max() < 1e-9
    assert np.abs(result.q - scenario.q0).max() < 1e-9


def test_initial_xi_given_wins_and_a_new_q0_finds_a_new_equilibrium():
    scenario = load_scenario("panda-mount-line")
    given = scenario.replace(xi0=np.array([0.001, 0.0, -0.03, 0.0]))
    np.testing.assert_array_equal(given.xi0, [0.001, 0.0, -0.03, 0.0])
    np.testing.assert_allclose(given.xi_eq, scenario.xi_eq, rtol=0, atol=1e-12)
    q0 = scenario.q0 + 0.3
    moved = scenario.replace(q0=q0)
    expected = base_equilibrium(build_pinocchio(scenario.robot), q0)
    np.testing.assert_allclose(moved.xi0, expected, rtol=0, atol=1e-15)
    assert abs(moved.xi0[3] - scenario.xi0[3]) > 1e-4  # the tilt follows the arm's centre of mass


# --- bad input: one line, exit 2, naming the field --------------------------------------------------------------

BAD = [
    (
        {"mount": 'axes = ["x", "w"]\nmass = 1.0\ninertia = [0.1, 0.1, 0.1]\nstiffness = [1.0, 1.0]\ndamping = 0.0\n'},
        "mount.axes: unknown axis 'w'; allowed: x, y, z, rx, ry, rz",
    ),
    (
        {"mount": 'axes = ["x", "x"]\nmass = 1.0\ninertia = [0.1, 0.1, 0.1]\nstiffness = [1.0, 1.0]\ndamping = 0.0\n'},
        r"mount.axes: each axis may appear once, got \['x', 'x'\]",
    ),
    (
        {"extra": '[[base]]\njoint = "panda_joint1"\nstiffness = 1.0\ndamping = 1.0\n'},
        "mount: robot file panda.toml gives both",
    ),
    (
        {
            "mount": 'axes = ["x", "ry"]\nmass = 1.0\ninertia = [0.1, 0.1, 0.1]\nstiffness = [1.0, 2.0, 3.0]\ndamping '
                     '= 0.0\n'
        },
        "mount.stiffness: must be a scalar, 2 values or a 2x2 matrix",
    ),
    (
        {
            "mount": 'axes = ["x", "ry"]\nmass = 1.0\ninertia = [0.1, 0.1, 0.1]\nstiffness = [[1.0, 2.0], [2.0, '
                     '1.0]]\ndamping = 0.0\n'
        },
        "mount.stiffness: must be positive",
    ),
    (
        {
            "mount": 'axes = ["x", "ry"]\nmass = 1.0\ninertia = [0.1, 0.1, 0.1]\nstiffness = [[1.0, 0.5], [0.0, '
                     '1.0]]\ndamping = 0.0\n'
        },
        "mount.stiffness: must be symmetric",
    ),
    (
        {"mount": 'axes = ["x"]\nmass = 1.0\ninertia = [0.1, 0.1]\nstiffness = 1.0\ndamping = 0.0\n'},
        "mount.inertia: must be 3 principal",
    ),
    (
        {"mount": 'axes = ["x"]\nmass = 1.0\ninertia = [0.1, 0.1, 0.1]\nstiffness = 1.0\n'},
        "mount.damping: required key is missing",
    ),
    (
        {"lock": "panda_gripper = 0.01"},
        "lock.panda_gripper: not a moving joint of panda.urdf; allowed: panda_finger_joint1, panda_finger_joint2$",
    ),
    ({"lock": "panda_joint3 = 0.5"}, "lock.panda_joint3: is a base or arm joint"),
    (
        {"urdf": '"example-robot-data:pandas"'},
        "urdf: unknown example-robot-data robot 'pandas'; allowed: .*, panda, .*xarm7",
    ),
    (
        {
            "mount": 'axes = ["x", "y", "z", "ry"]\nmass = 12.0\ninertia = [0.3, 0.3, 0.5]\nstiffness = [8000.0, '
                     '8000.0, 8000.0, 1.0]\n'
            "damping = 1.0\n"
        },
        "initial.xi: .*stiffer mount",
    ),
]


@pytest.mark.parametrize("kw, expected", BAD)
def test_bad_real_robot_input_is_one_line_naming_the_field(tmp_path, capsys, kw, expected):
    scenario = write_scenario(tmp_path, write_panda(tmp_path, **kw), duration=0.2, settle=0.0)
    assert cli.main(["run", str(scenario), "--no-plots", "--out", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert re.search(expected, err), err


def test_reproduce_reports_the_real_robots_on_both_plants(tmp_path):
    from flexbase.analysis.reproduce import reproduce

    report = reproduce(tmp_path, controllers=(), scenarios=(), beyond=(), paths=(), progress=False).read_text()
    section = report[report.index("## Real robots"):]
    for name in REAL_SCENARIOS:
        assert f"### {name}" in section and (tmp_path / name / "vibration.png").stat().st_size > 10_000
        for plant, folder in (("pinocchio", "pinv"), ("mujoco", "pinv-mujoco")):
            summary = json.loads((tmp_path / name / folder / "summary.json").read_text())
            assert summary["plant"] == plant and summary["completed"]
            row = f"| pinv | {plant} | True | 4.000 | {1e3 * summary['peak_base_vibration_m']:.4f} |"
            assert row in section, (row, section)


def test_controller_object_at_the_equilibrium_gives_the_arms_gravity_torques():
    """At rest at xi_eq, q0 and t = 0 every controller's torque is the gravity load of the arm joints (Pinocchio's
    g)."""
    import flexbase

    scenario = load_scenario("panda-mount-line")
    ctrl = flexbase.Controller.from_scenario(scenario)
    k, n = scenario.robot.k, scenario.robot.n
    tau = ctrl.step(0.0, scenario.xi_eq, scenario.q0, np.zeros(k), np.zeros(n))
    pm = build_pinocchio(scenario.robot)
    g = pin.computeGeneralizedGravity(pm.model, pm.data, np.concatenate([scenario.xi_eq, scenario.q0]))
    assert np.abs(g[k:]).max() > 1.0
    np.testing.assert_allclose(tau, g[k:], rtol=0, atol=1e-9)
