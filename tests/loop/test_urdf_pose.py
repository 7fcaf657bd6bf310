"""The 6-D pose task: rotation maths against SciPy, and closed-loop tracking of a line with a turn on both plants.

The tracking is judged from the logged joint angles by MuJoCo's own forward
kinematics against the desired pose written out here (quintic timing,
R_d = exp(sigma Phi) R0), so nothing of flexbase's pose code is the reference.
"""

import mujoco
import numpy as np
import pandas as pd
import pytest
from conftest import write_flex7_pose
from scipy.spatial.transform import Rotation

from flexbase import cli
from flexbase.dynamics.linalg import exp3, log3
from flexbase.errors import FlexbaseError
from flexbase.loop.kernels import pose_error
from flexbase.loop.log import log_columns
from flexbase.loop.scenario import load_scenario
from flexbase.plants.mujoco_model import build_mujoco
from flexbase.robots.schema import load_robot_toml

Q0 = [0.0, 0.6, 0.0, -1.2, 0.0, 0.8, 0.0]
TURN = [0.0, -0.2, -0.1, 0.3, -0.2, 0.4]  # m, then a rotation vector [rad] (|Phi| = 0.54 rad)
DURATION, SETTLE = 1.0, 0.2


def _rotation_vectors(rng):
    axes = rng.normal(size=(40, 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    angles = np.concatenate(
        [
            [0.0, 1e-9, 1e-7, 1e-6, 1e-4, 0.3, 1.0, 2.0, 3.0, np.pi - 1e-3, np.pi - 1e-6, np.pi],
            rng.uniform(0, np.pi, 28),
        ]
    )
    return axes * angles[:, None]


def test_exp3_and_log3_match_scipy_from_zero_to_pi():
    for w in _rotation_vectors(np.random.default_rng(1)):
        R = Rotation.from_rotvec(w).as_matrix()
        np.testing.assert_allclose(exp3(w), R, rtol=0, atol=1e-14)
        back = log3(R)
        np.testing.assert_allclose(Rotation.from_rotvec(back).as_matrix(), R, rtol=0, atol=1e-12)
        if np.linalg.norm(w) < np.pi - 1e-6:  # at pi, w and -w are the same rotation
            np.testing.assert_allclose(back, w, rtol=0, atol=1e-9)


def test_pose_error_is_position_difference_and_rotation_from_actual_to_desired():
    rng = np.random.default_rng(2)
    for _ in range(20):
        pd_, tip = rng.normal(size=6), rng.normal(size=6)
        e = pose_error(pd_, tip)
        np.testing.assert_allclose(e[:3], pd_[:3] - tip[:3], rtol=0, atol=1e-15)
        R_err = Rotation.from_rotvec(pd_[3:]) * Rotation.from_rotvec(tip[3:]).inv()  # R_d R^T
        np.testing.assert_allclose(e[3:], R_err.as_rotvec(), rtol=0, atol=1e-12)


def _scenario(folder, controller, displacement, name):
    robot = write_flex7_pose(folder)
    path = folder / f"{name}.toml"
    path.write_text(
        f'# pose\nrobot = "{robot.name}"\ncontroller = "{controller}"\nsettle = {SETTLE}\n'
        f'[initial]\nq = {Q0}\n[path]\ntype = "line"\ndisplacement = {displacement}\nduration = {DURATION}\n'
        "[gains]\nb_b_threshold = 1.0e6\n"
    )
    return path


def test_pose_displacement_takes_3_or_6_values(tmp_path):
    held = load_scenario(_scenario(tmp_path, "pinv-vs", [0.0, -0.2, -0.1], "held"))
    np.testing.assert_array_equal(held.displacement, [0.0, -0.2, -0.1, 0.0, 0.0, 0.0])
    with pytest.raises(FlexbaseError, match="path.displacement: the pose task takes 3 values"):
        held.replace(displacement=[0.1, 0.2])
    with pytest.raises(FlexbaseError, match="path.displacement: the rotation vector .* shorter than pi"):
        held.replace(displacement=[0.0, 0.0, 0.0, 0.0, 0.0, 3.2])


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The turn with pinv-vs on both plants, and the line holding the start orientation (pinv-vs: the controller the
    other runs compiled)."""
    folder = tmp_path_factory.mktemp("pose")
    cases = {"pinv-vs-pinocchio": ("pinv-vs", TURN, "pinocchio"), "pinv-vs-mujoco": ("pinv-vs", TURN, "mujoco"),
             "held-pinocchio": ("pinv-vs", TURN[:3], "pinocchio")}
    out = {}
    for label, (controller, displacement, plant) in cases.items():
        scenario = _scenario(folder, controller, displacement, label)
        assert cli.main(["run", str(scenario), "--plant", plant, "--no-plots", "--out", str(folder / label)]) == 0
        out[label] = (
            pd.read_csv(folder / label / "timeseries.csv"),
            np.array(displacement + [0.0] * (6 - len(displacement))),
        )
    return load_robot_toml(folder / "flex7_pose.toml"), out


def _mujoco_poses(robot, df):
    """Tip position (N, 3) [m] and orientation (N, 3, 3) from the logged xi, q by MuJoCo's forward kinematics."""
    mm = build_mujoco(robot, 1e-3)
    site = mujoco.mj_name2id(mm.model, mujoco.mjtObj.mjOBJ_SITE, robot.tip_frame)
    qpos = df[[f"xi_{j + 1}" for j in range(robot.k)] + [f"q_{j + 1}" for j in range(robot.n)]].to_numpy()
    pos, rot = np.zeros((len(df), 3)), np.zeros((len(df), 3, 3))
    for i, row in enumerate(qpos):
        mm.data.qpos[:] = row
        mujoco.mj_kinematics(mm.model, mm.data)
        pos[i], rot[i] = mm.data.site_xpos[site], mm.data.site_xmat[site].reshape(3, 3)
    return pos, rot


@pytest.mark.parametrize("label", ["pinv-vs-pinocchio", "pinv-vs-mujoco", "held-pinocchio"])
def test_pose_task_tracks_a_line_with_a_turn(runs, label):
    """Sub-millimetre position error and under 1 mrad orientation error all along the path, on both plants."""
    robot, results = runs
    df, d = results[label]
    assert df["t"].iloc[-1] == pytest.approx(DURATION + SETTLE)
    pos, rot = _mujoco_poses(robot, df)
    s = np.clip(df["t"].to_numpy() / DURATION, 0.0, 1.0)
    sigma = 10 * s**3 - 15 * s**4 + 6 * s**5
    pos_des = pos[0] + sigma[:, None] * d[:3]
    rot_des = Rotation.from_rotvec(sigma[:, None] * d[3:]) * Rotation.from_matrix(rot[0])
    angle = (rot_des * Rotation.from_matrix(rot).inv()).magnitude()
    assert np.linalg.norm(pos - pos_des, axis=1).max() < 1e-3
    assert angle.max() < 1e-3
    # the logged rotation vector is the orientation relative to the start, world frame
    logged = Rotation.from_rotvec(df[["tip_r1", "tip_r2", "tip_r3"]].to_numpy()) * Rotation.from_matrix(rot[0])
    assert (logged * Rotation.from_matrix(rot).inv()).magnitude().max() < 1e-9


def test_pose_csv_has_the_spec_columns_first_then_the_extras(runs):
    """SPEC section 5's columns in its order (a 3-D task adds tip_z, tip_des_z), then arm_com_z/az, then the rotation
    vectors."""
    robot, results = runs
    header = list(results["pinv-vs-pinocchio"][0].columns)
    k, n = robot.k, robot.n
    spec = (
        ["t"]
        + [
            f"{c}_{j}"
            for c, count in (("xi", k), ("vb", k), ("ab", k), ("q", n), ("dq", n), ("tau", n))
            for j in range(1, count + 1)
        ]
        + [
            "tip_x",
            "tip_y",
            "tip_z",
            "tip_des_x",
            "tip_des_y",
            "tip_des_z",
            "tip_err",
            "det_jvs",
            "b_b",
            "vs_active",
            "arm_com_x",
            "arm_com_y",
            "arm_com_ax",
            "arm_com_ay",
        ]
    )
    extras = ["arm_com_z", "arm_com_az", "tip_r1", "tip_r2", "tip_r3", "tip_des_r1", "tip_des_r2", "tip_des_r3"]
    assert header[: len(spec) + len(extras)] == spec + extras
    assert header == [c for c, _, _ in log_columns(k, n, robot.m)]  # the rest: the other declared signals
