"""Beyond the paper: pinv-bvs, pinv-bvs-sd, pinv-bvs-sd-replan (README "Beyond the paper").

References: the damped least squares solved independently (numpy lstsq on the
stacked system), the null-space projector I - J^+ J, an analytic distance to a
line, central differences of the warped reference, and the issue's targets
measured against the paper's method pinv-vs in the same closed loop, on both
plants and in a seeded robustness run.
"""

import types

import numpy as np
import pytest
from conftest import blocks, control_input, random_states, resolve

from flexbase.analysis.robustness import robustness
from flexbase.controllers.pinv_bvs import bounded_vs
from flexbase.controllers.trajectory import WARP, line_plan, warped
from flexbase.dynamics.pinocchio import build_pinocchio, pinocchio_terms
from flexbase.loop.metrics import path_deviation
from flexbase.loop.scenario import load_scenario
from flexbase.loop.simulate import simulate
from flexbase.robots.model import paper_3r
from flexbase.structs import ControlParams

G = 30.0
NEW = ("pinv-bvs", "pinv-bvs-sd", "pinv-bvs-sd-replan")


def _lstsq_reference(J, H_bm, vb, dq, G_b, rho, k_s):
    """The damped least squares by numpy lstsq on [H_n; lambda I] beta = [G_b vb; lambda beta_0], U from the SVD."""
    m, n = J.shape
    U = np.linalg.svd(J)[2][m:].T
    Hn = H_bm @ U
    lam = rho * np.linalg.norm(H_bm)
    beta0 = -k_s * U.T @ dq
    A = np.vstack([Hn, lam * np.eye(n - m)])
    b = np.concatenate([G_b @ vb, lam * beta0])
    return U @ np.linalg.lstsq(A, b, rcond=None)[0]


@pytest.mark.parametrize("name", NEW)
def test_tip_term_is_the_pseudoinverse_and_the_null_term_leaves_the_tip_alone(planar_robot, name):
    params = (G * np.eye(planar_robot.k), 1e4)
    rng = np.random.default_rng(51)
    for x in random_states(planar_robot, 10, seed=52):
        J, H_bm, H_m, vb, dq = blocks(planar_robot, x)
        L, r, det, b_b, on = resolve(name, J, H_bm, H_m, vb, dq, params)
        w = rng.normal(size=planar_robot.m)
        np.testing.assert_allclose(L, np.linalg.pinv(J), atol=1e-10)
        np.testing.assert_allclose(J @ (L @ w + r), w, atol=1e-9)
        assert on and np.isfinite(b_b)


@pytest.mark.parametrize("k_s", [0.0, 3.0])
def test_bounded_term_is_the_damped_least_squares(planar_robot, k_s):
    G_b = G * np.eye(planar_robot.k)
    for x in random_states(planar_robot, 10, seed=53):
        J, H_bm, H_m, vb, dq = blocks(planar_robot, x)
        p = ControlParams(G_b, 0.0, 0.0, np.zeros(0))
        _, r, _, _, _ = bounded_vs(control_input(J, H_bm, H_m, vb, dq), p, 0.2, k_s)
        np.testing.assert_allclose(r, _lstsq_reference(J, H_bm, vb, dq, G_b, 0.2, k_s), atol=1e-9)


def test_small_damping_gives_the_papers_constraint_away_from_singularities():
    robot = paper_3r()
    G_b = G * np.eye(1)
    for x in random_states(robot, 10, seed=54):
        J, H_bm, H_m, vb, dq = blocks(robot, x)
        if abs(np.linalg.det(np.vstack([J, H_bm]))) < 1e-2:
            continue
        _, r, det, b_b, _ = bounded_vs(
            control_input(J, H_bm, H_m, vb, dq), ControlParams(G_b, 0.0, 0.0, np.zeros(0)), 1e-6, 0.0
        )
        np.testing.assert_allclose(H_bm @ r, G_b @ vb, rtol=1e-6)  # eq. (5) met, as pinv-vs does
        assert b_b == pytest.approx(1.0 / det, rel=1e-6)


def test_at_the_singularity_the_term_is_bounded_and_damps_the_self_motion():
    robot = paper_3r()
    rng = np.random.default_rng(55)
    J, H_bm, H_m, vb, dq = blocks(robot, random_states(robot, 1, seed=56)[0])
    H_sing = (rng.normal(size=2) @ J)[None, :]  # H_bm in the row space of J: det J_vs = 0
    _, r, det, b_b, _ = bounded_vs(
        control_input(J, H_sing, H_m, vb, dq), ControlParams(G * np.eye(1), 0.0, 0.0, np.zeros(0)), 0.2, 3.0
    )
    assert det == pytest.approx(0.0, abs=1e-12)
    N = np.eye(3) - np.linalg.pinv(J) @ J
    np.testing.assert_allclose(r, -3.0 * N @ dq, atol=1e-9)  # nothing left to suppress: pure self-motion damping
    assert abs(b_b) < 1e-9  # share ~ h^2 / lambda^2 goes to 0 faster than det


def _line_info(p0, d):
    """What :func:`path_deviation` reads of a result's ``info`` for a line path from ``p0`` by ``d``."""
    p0, d = np.asarray(p0, dtype=float), np.asarray(d, dtype=float)
    return types.SimpleNamespace(path_type="line", path_start=p0, path={"displacement": d, "duration": 1.0},
                                 plan=line_plan(p0, d, 1.0))


def test_path_deviation_is_the_distance_to_the_segment():
    t = np.arange(4) * 0.5
    tip = np.array([[0.0, 0.0], [0.5, 0.3], [1.0, -0.2], [1.5, 0.0]])
    tip_des = np.array([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [1.0, 0.0]])
    res = types.SimpleNamespace(t=t, tip=tip, tip_des=tip_des, info=_line_info([0.0, 0.0], [1.0, 0.0]))
    dist, arrival = path_deviation(res)
    np.testing.assert_allclose(dist, [0.0, 0.3, 0.2, 0.5])  # beyond the end: distance to the end point
    assert arrival == 0.5 * 2


def test_path_deviation_measures_only_the_position_of_a_spatial_tip():
    """m = 6 (position, then orientation [rad]): an orientation off its line is no distance from the path."""
    t = np.arange(3) * 0.5
    tip = np.array([[0, 0, 0, 0, 0, 0], [0.5, 0, 0.1, 2.0, -1.0, 0.3], [1.0, 0, 0, 0.5, 0.5, 0.5]])
    tip_des = np.array([[0, 0, 0, 0, 0, 0], [0.5, 0, 0, 0.25, 0, 0], [1.0, 0, 0, 0.5, 0, 0]])
    res = types.SimpleNamespace(t=t, tip=tip, tip_des=tip_des, info=_line_info([0.0] * 6, [1.0, 0, 0, 0.5, 0, 0]))
    dist, arrival = path_deviation(res)
    np.testing.assert_allclose(dist, [0.0, 0.1, 0.0])  # the z offset only
    assert arrival == 1.0


def test_warped_reference_stays_on_the_line_and_its_acceleration_is_the_derivative():
    """Drive the reference with fake model terms whose coupling dips to zero; v and a against central differences.

    Over a sample the planner holds tau'' (its z update is exact for that), so p(t) = p0 + sigma(tau(t)/T) d with
    tau quadratic in t.  At each sample, p and v are evaluated at tau(t +- h) on that flow (h = 1e-4 s) and
    differenced; a central difference is off by at most h^2/6 max|f'''|.  With u = tau/T, |u'| <= 1/T and
    |u''| <= omega (1 - f_min) / T (tau' stays in [f_min, 1], asserted), and the quintic's bounds
    |sigma''| <= 10/sqrt(3), |sigma'''| <= 60, |sigma''''| <= 360:
    |p'''| <= (60 u'^3 + 3 |sigma''| u' u'') |d| and |v'''| = |p''''| <= (360 u'^4 + 6 60 u'^2 u'' + 3 |sigma''| u''^2)
    |d|,
    for T = 3 s tolerances of 1.2e-8 m/s and 8.3e-8 m/s^2 (rounding adds ~1e-12).  Samples whose +-h flow
    reaches tau = 0 or T are left out (sigma''' jumps there).
    """
    robot = paper_3r()
    x0 = np.concatenate([[0.0], [0.0, 0.5, 0.5], [0.0], [0.0, 0.0, 0.0]])
    terms0 = pinocchio_terms(x0, build_pinocchio(robot))
    M, Jt = terms0.M, terms0.Jt
    J = Jt[:, 1:]
    dt, T, h = 1e-3, 3.0, 1e-4
    p0, d = np.array([0.2, 0.3]), np.array([-1.0, 0.0])
    plan = line_plan(p0, d, T)
    ref, params, _ = warped(types.SimpleNamespace(dt=dt), p0, None, lambda shaper=None: plan)
    _, f_min, omega, _ = WARP
    z = np.array([0.0, 1.0])
    P, V, A, dP, dV = [], [], [], [], []
    for i in range(int(5.0 / dt)):
        c = np.cos(np.pi * i * dt / 3.0)  # coupling: 1 -> 0 (det J_vs = 0 at 1.5 s) -> -1
        Mi = M.copy()
        Mi[0, 1:] = c * M[0, 1:] + (1 - abs(c)) * (np.array([1.0, 0.0]) @ J)  # singular at c = 0
        terms = terms0._replace(M=Mi)
        p, v, a, z_next = ref(i * dt, z, terms, 1, params)
        tau, rate, acc = z[0], z[1], (z_next[1] - z[1]) / dt
        assert f_min <= rate <= 1.0 and abs(acc) <= omega * (1.0 - f_min) + 1e-12
        if h * rate < tau < T - h * rate:
            flow = [np.array([tau + rate * e + 0.5 * acc * e * e, rate + acc * e]) for e in (h, -h)]
            (pp, vp, _, _), (pm, vm, _, _) = (ref(i * dt, zf, terms, 1, params) for zf in flow)
            dP.append((pp - pm) / (2 * h)), dV.append((vp - vm) / (2 * h)), V.append(v), A.append(a)
        P.append(p)
        z = z_next
    P, V, A, dP, dV = map(np.array, (P, V, A, dP, dV))
    dist, _ = path_deviation(types.SimpleNamespace(t=np.arange(len(P)) * dt, tip=P, tip_des=P, info=_line_info(p0, d)))
    assert dist.max() < 1e-12
    assert np.all(np.diff(P[:, 0]) <= 0.0)  # never runs backwards along the line
    u1, u2, s2 = 1.0 / T, omega * (1.0 - f_min) / T, 10.0 / np.sqrt(3.0)
    tol_v = h**2 / 6 * (60 * u1**3 + 3 * s2 * u1 * u2) * np.linalg.norm(d) + 1e-12
    tol_a = h**2 / 6 * (360 * u1**4 + 360 * u1**2 * u2 + 3 * s2 * u2**2) * np.linalg.norm(d) + 1e-12
    assert len(V) > 3000 and np.abs(A).max() > 0.1  # most of the path is checked, and it accelerates
    np.testing.assert_allclose(dP, V, rtol=0, atol=tol_v)
    np.testing.assert_allclose(dV, A, rtol=0, atol=tol_a)
    arrival = np.flatnonzero(np.all(P == p0 + d, axis=1))[0] * dt
    assert T < arrival <= T + WARP[3] + 0.1  # slowed, within the lag budget


def _summaries(scenario, plant="pinocchio"):
    base = load_scenario(scenario).replace(plant=plant)
    return {c: simulate(base.replace(controller=c)).summary() for c in ("pinv-vs", *NEW)}


KEYS = (
    "peak_base_deflection_m",
    "residual_base_deflection_m",
    "max_tip_error_m",
    "rms_tip_error_m",
    "max_path_error_m",
    "max_joint_speed_rad_s",
)


def _meets_the_issue_targets(best, ref):
    """pinv-bvs-sd-replan's metrics against pinv-vs's: the issue's targets on paper-fast (T = 3 s)."""
    assert best["peak_base_deflection_m"] <= 0.6 * ref["peak_base_deflection_m"]
    assert best["residual_base_deflection_m"] <= 0.5 * ref["residual_base_deflection_m"]
    assert best["max_path_error_m"] < 1e-3 and best["path_end_time_s"] <= 3.0 + 1.0


@pytest.mark.parametrize("plant", ["pinocchio", "mujoco"])
def test_issue_targets_on_paper_fast(plant):
    s = _summaries("paper-fast", plant)
    assert all(v["completed"] for v in s.values())
    _meets_the_issue_targets(s["pinv-bvs-sd-replan"], s["pinv-vs"])
    # self-motion damping is what removes the residual drift: it beats the same controller without it
    assert s["pinv-bvs-sd"]["residual_base_deflection_m"] < 0.2 * s["pinv-bvs"]["residual_base_deflection_m"]


def test_paper_slow_is_not_worse():
    s = _summaries("paper-slow")
    ref = s["pinv-vs"]
    for name in ("pinv-bvs-sd", "pinv-bvs-sd-replan"):
        for key in KEYS:
            assert s[name][key] <= 1.1 * ref[key], (name, key)
    assert s["pinv-bvs-sd-replan"]["path_end_time_s"] <= 9.0 + 1.0


def test_robustness_medians_meet_the_targets(tmp_path):
    """flexbase robustness on paper-fast: 5 seeded draws of +-10 % model error and a measured base acceleration
    with 0.02 m/s^2 noise (benchmarks/beyond_paper.py's setting); the medians meet the issue's targets."""
    table = robustness(load_scenario("paper-fast"), tmp_path, controllers=["pinv-vs", "pinv-bvs-sd-replan"], samples=5,
                       seed=0, model_error_pct=10.0, base_acceleration="measured", accel_noise=0.02, workers=1,
                       progress=False, plots=False)
    assert (table.error == "").all() and table.completed.all()
    med = table.groupby("controller")[["peak_base_deflection_m", "residual_base_deflection_m"]].median()
    best = table[table.controller == "pinv-bvs-sd-replan"]
    _meets_the_issue_targets({**med.loc["pinv-bvs-sd-replan"], "max_path_error_m": best.max_path_error_m.max(),
                              "path_end_time_s": best.path_end_time_s.max()}, med.loc["pinv-vs"])
