"""Singularity maps: det J_vs against Pinocchio, kinematic singularities, self-motion against forward kinematics,
and the paper-slow run crossing det J_vs = 0 where the maps put the algorithmic singularity."""

import json

import numpy as np
import pandas as pd
import pytest

from flexbase.analysis.self_motion import nearest_configuration, self_motion, singularity_measures, wrap
from flexbase.analysis.singularity_map import joint_space_map, manifold_stats, singularity_map
from flexbase.cli import main
from flexbase.dynamics.pinocchio import build_pinocchio, pinocchio_terms
from flexbase.loop.scenario import load_scenario
from flexbase.loop.simulate import simulate
from flexbase.robots.model import paper_3r

PAPER_Q = np.array([0.0, 0.5, 0.5])


def _pinocchio_tip_and_det(robot, q):
    """Tip (2,) and det [J; H_bm] from Pinocchio, base undeflected: the independent reference."""
    pm = build_pinocchio(robot)
    x = np.concatenate([np.zeros(robot.k), q, np.zeros(robot.k + robot.n)])
    M, _, Jt, _, tip, *_ = pinocchio_terms(x, pm)
    k = robot.k
    return np.asarray(tip)[:2], float(np.linalg.det(np.vstack([Jt[:, k:], M[:k, k:]])))


def test_det_jvs_matches_pinocchio(planar_robot):
    rng = np.random.default_rng(3)
    Q = rng.uniform(-np.pi, np.pi, (20, planar_robot.n))
    det, det_jjt = singularity_measures(planar_robot, Q)
    pm = build_pinocchio(planar_robot)
    k = planar_robot.k
    for q, d, j in zip(Q, det, det_jjt):
        x = np.concatenate([np.zeros(k), q, np.zeros(k + planar_robot.n)])
        M, _, Jt, *_ = pinocchio_terms(x, pm)
        J = Jt[:2, k:]
        assert d == pytest.approx(np.linalg.det(np.vstack([J, M[:k, k:]])), rel=1e-9, abs=1e-14)
        assert j == pytest.approx(np.linalg.det(J @ J.T), rel=1e-9, abs=1e-14)


def test_kinematic_singularities_are_the_stretched_and_folded_arm():
    robot = paper_3r()
    frame = joint_space_map(robot, [0.3, 0.0, 0.0], resolution=37)
    jjt = frame["det_jjt"].to_numpy()
    singular = jjt <= 1e-12 * jjt.max()
    analytic = np.isclose(np.abs(np.sin(frame["q_2"])), 0, atol=1e-9) & np.isclose(
        np.abs(np.sin(frame["q_3"])), 0, atol=1e-9
    )
    assert singular.sum() == 9  # (0 or +-pi)^2 on the closed grid
    np.testing.assert_array_equal(singular, analytic)


@pytest.mark.parametrize("tip, loops", [((0.771, 0.312), 1), ((0.35, 0.0), 2), ((0.0, 0.05), 2), ((0.6, -0.3), 1)])
def test_self_motion_reaches_the_tip_and_is_a_closed_curve(tip, loops):
    robot = paper_3r()
    found = self_motion(robot, tip, samples=181)
    assert len(found) == loops
    for loop in found:
        for q in loop[::17]:
            assert np.allclose(_pinocchio_tip_and_det(robot, q)[0], tip, atol=1e-12)
        steps = np.linalg.norm(wrap(np.roll(loop, -1, axis=0) - loop), axis=1)
        assert steps.max() < 0.2  # neighbours, closing back onto the first row


def test_self_motion_is_empty_out_of_reach():
    robot = paper_3r()
    assert self_motion(robot, (0.95, 0.0)) == []
    assert manifold_stats(robot, (0.95, 0.0), PAPER_Q)["components"] == 0


def test_nearest_configuration_recovers_the_paper_start():
    robot = paper_3r()
    tip, _ = _pinocchio_tip_and_det(robot, PAPER_Q)
    np.testing.assert_allclose(nearest_configuration(robot, tip, PAPER_Q), PAPER_Q, atol=1e-7)
    # another reference picks another configuration with the same tip
    other = nearest_configuration(robot, tip, [0.5, -0.5, -0.5])
    assert np.linalg.norm(other - PAPER_Q) > 0.5
    assert np.allclose(_pinocchio_tip_and_det(robot, other)[0], tip, atol=1e-12)


def test_paper_slow_crosses_the_mapped_singularity(tmp_path, capsys):
    robot = paper_3r()
    summary = singularity_map(robot, load_scenario("paper-slow"), tmp_path, resolution=91, workspace_resolution=9)
    stages = [line.split(":")[1].split()[0] for line in capsys.readouterr().err.splitlines()]
    assert stages == ["simulating", "joint-space", "workspace"]  # progress on stderr, one line per stage
    for name in ("joint_space.png", "workspace.png", "self_motion.png", "joint_space.csv", "workspace.csv", "path.csv"):
        assert (tmp_path / name).stat().st_size > 0
    assert json.loads((tmp_path / "summary.json").read_text()) == summary
    assert len(summary["crossings"]) == 1
    crossing = summary["crossings"][0]
    # the map's det J_vs = 0 along q(t) is where the run's own logged det J_vs changed sign (one 1 ms sample)
    run = simulate(load_scenario("paper-slow")).summary()["singularity_crossings_s"]
    assert len(run) == 1 and crossing["t_s"] == pytest.approx(run[0], abs=1e-3)
    q_c = np.array(crossing["q_rad"])
    # Pinocchio's det J_vs is ~0 there and changes sign across it along the path
    path = pd.read_csv(tmp_path / "path.csv")
    i = int(np.searchsorted(path["t"], crossing["t_s"]))
    before = _pinocchio_tip_and_det(robot, path.loc[i - 20, ["q_1", "q_2", "q_3"]].to_numpy(float))[1]
    after = _pinocchio_tip_and_det(robot, path.loc[i + 20, ["q_1", "q_2", "q_3"]].to_numpy(float))[1]
    assert before * after < 0
    scale = np.abs(path["det_jvs_map"]).max()
    assert abs(_pinocchio_tip_and_det(robot, q_c)[1]) < 1e-4 * scale
    # the map's det at the run's q(t) is the det the run logged (base deflection does not enter)
    np.testing.assert_allclose(path["det_jvs_map"], path["det_jvs"], rtol=1e-9, atol=1e-12 * scale)
    # in the joint-space panel (q1 held at the crossing) the zero contour runs through (q2, q3) of the crossing
    js = pd.read_csv(tmp_path / "joint_space.csv")
    assert np.allclose(js["q_1"], q_c[0])
    near = np.hypot(js["q_2"] - q_c[1], js["q_3"] - q_c[2]) < 0.15
    assert js.loc[near, "det_jvs"].min() < 0 < js.loc[near, "det_jvs"].max()
    # on the self-motion manifold of the crossing's tip, det J_vs changes sign next to the run's configuration
    for loop in self_motion(robot, crossing["tip_m"], 721):
        det = singularity_measures(robot, loop)[0]
        j = int(np.argmin(np.linalg.norm(wrap(loop - q_c), axis=1)))
        if np.linalg.norm(wrap(loop[j] - q_c)) < 0.02:
            window = det[max(j - 3, 0) : j + 4]
            assert window.min() < 0 < window.max()
            break
    else:
        pytest.fail("the run's configuration at the crossing is not on its tip's self-motion manifold")


@pytest.mark.parametrize(
    "option, value, most",
    [
        ("--resolution", "0", 1441),
        ("--resolution", "1", 1441),
        ("--workspace-resolution", "1", 201),
        ("--workspace-resolution", "202", 201),
    ],
)
def test_cli_rejects_grids_out_of_bounds(tmp_path, capsys, option, value, most):
    assert main(["singularity-map", option, value, "--out", str(tmp_path / "m")]) == 2
    err = capsys.readouterr().err.strip()
    assert (
        err
        == f"flexbase: error: {option}: must be a whole number of grid points per axis from 2 to {most}, got {value}"
    )
    assert not (tmp_path / "m").exists()


def test_cli_any_other_robot_gets_the_sampled_distribution(tmp_path, capsys):
    """A robot without a 3R self-motion gets the sampled statistics (issue 10), not the exact maps."""
    assert main(["singularity-map", "planar-4r-xy", "--samples", "50", "--out", str(tmp_path / "m")]) == 0
    summary = json.loads((tmp_path / "m" / "summary.json").read_text())
    assert summary["samples"] == 50 and 0.0 <= summary["share_in_switched_off_band"] <= 1.0
    assert main(["singularity-map", "planar-4r-xy", "--samples", "3", "--out", str(tmp_path / "n")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--samples:" in err and not (tmp_path / "n").exists()


def test_any_robot_conditioning_against_pinocchio_and_the_runs_switching(tmp_path):
    """Beyond planar 3R: det J_vs of the samples is det [J; H_bm] from Pinocchio's own Jacobian and mass matrix,
    sigma_min(H_bm P) that of H_bm times a null-space basis of J, and the share of a run's path in the band is the
    share of its samples where pinv-vs had switched vibration suppression off (by the paper's rule, 1e4)."""
    import pinocchio as pin
    from scipy.linalg import null_space

    from flexbase.analysis.singularity_map import conditioning_statistics
    from flexbase.dynamics.pinocchio import build_pinocchio
    from flexbase.robots.model import planar_4r_xy

    robot = planar_4r_xy()
    scenario = load_scenario("planar-4r-xy").replace(b_b_threshold=1.0e4)
    summary = conditioning_statistics(robot, tmp_path, samples=200, seed=3, scenario=scenario)
    frame = pd.read_csv(tmp_path / "samples.csv")
    pm = build_pinocchio(robot)
    for _, row in frame.iloc[:20].iterrows():
        q = np.concatenate([np.zeros(2), row[[f"q_{j + 1}" for j in range(4)]].to_numpy()])
        J = pin.computeFrameJacobian(pm.model, pm.data, q, pm.tip_id, pin.LOCAL_WORLD_ALIGNED)[:2, 2:]
        H_bm = pin.crba(pm.model, pm.data, q)[:2, 2:]
        assert row.det_jvs == pytest.approx(np.linalg.det(np.vstack([J, H_bm])), rel=1e-9, abs=1e-15)
        assert row.sigma_min == pytest.approx(np.linalg.svd(H_bm @ null_space(J), compute_uv=False)[-1], rel=1e-9)
    ranges = np.array(summary["joint_ranges"])
    assert np.all(frame[[f"q_{j + 1}" for j in range(4)]].to_numpy() >= ranges[:, 0])
    assert summary["share_in_switched_off_band"] == pytest.approx(np.mean(np.abs(frame.det_jvs) < 1e-4))
    run = simulate(scenario)
    assert summary["path"]["share_in_switched_off_band"] == pytest.approx(1.0 - run.vs_active.mean())
    assert (tmp_path / "distribution.png").exists()
