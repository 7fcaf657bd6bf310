"""Issue 11's methods: input shaping, the reaction null-space composite law, the gain rule, the recommended default.

References: a damped oscillator integrated by scipy (the shaper's residual
vibration), the closed-form ZV/ZVD cancellation sums, the eigenvalues of the
closed-loop base's state matrix (the gain rule's damping ratios), numpy lstsq
on the stacked damped least squares (rns-composite), and the issue's targets
measured against pinv and pinv-vs in the same closed loop.
"""

import json

import numpy as np
import pytest
from conftest import blocks, control_input, random_states
from scipy.integrate import solve_ivp

from flexbase.cli import catalogue
from flexbase.controllers import control_params, controllers, get_controller
from flexbase.controllers.gain_rule import ZETA, base_modes, g_b, rule_gains
from flexbase.controllers.input_shaping import impulses
from flexbase.controllers.trajectory import line_plan, path_reference
from flexbase.loop.scenario import load_scenario
from flexbase.loop.simulate import simulate
from flexbase.robots.model import paper_3r


def _oscillator_residual(omega, zeta, times, amps, T):
    """Residual amplitude of x'' + 2 zeta omega x' + omega^2 x = omega^2 u(t) after u's end.

    u is the shaped quintic step.
    """
    plan = line_plan(np.zeros(1), np.ones(1), T)
    params = (plan.breaks, plan.coeffs, np.asarray(times, float), np.asarray(amps, float))
    u = lambda t: path_reference(t, np.zeros(2), None, 1, params)[0][0]  # noqa: E731
    t_end = T + times[-1]
    sol = solve_ivp(
        lambda t, y: [y[1], omega**2 * (u(t) - y[0]) - 2 * zeta * omega * y[1]],
        (0.0, t_end + 3.0),
        [0.0, 0.0],
        max_step=1e-3,
        rtol=1e-10,
        atol=1e-12,
        dense_output=True,
    )
    tt = np.linspace(t_end, t_end + 3.0, 3001)
    x, v = sol.sol(tt)
    return np.max(np.sqrt((x - 1.0) ** 2 + (v / omega) ** 2) * np.exp(zeta * omega * (tt - t_end)))


@pytest.mark.parametrize("kind", ["zv", "zvd"])
@pytest.mark.parametrize("zeta", [0.0, 0.05])
def test_shaper_cancels_the_modes_residual_vibration(kind, zeta):
    omega, T = 8.0, 0.6  # a path shorter than the period: the unshaped step rings
    times, amps = impulses(kind, [omega], [zeta])
    assert np.all(amps > 0) and abs(amps.sum() - 1.0) < 1e-12
    wd = omega * np.sqrt(1 - zeta**2)
    # the closed-form condition: the impulses' vector sum in the mode's rotating frame vanishes
    assert abs(np.sum(amps * np.exp(zeta * omega * times) * np.exp(1j * wd * times))) < 1e-12
    if kind == "zvd":  # ... and so does its derivative in omega (robust to frequency error)
        assert abs(np.sum(amps * times * np.exp(zeta * omega * times) * np.exp(1j * wd * times))) < 1e-12
    unshaped = _oscillator_residual(omega, zeta, np.zeros(1), np.ones(1), T)
    shaped = _oscillator_residual(omega, zeta, times, amps, T)
    assert unshaped > 0.05
    assert shaped < 1e-4 * unshaped


def test_zvd_is_robust_to_frequency_error_and_zv_less_so():
    omega, T = 8.0, 0.6
    res = {kind: _oscillator_residual(1.1 * omega, 0.0, *impulses(kind, [omega], [0.0]), T) for kind in ("zv", "zvd")}
    unshaped = _oscillator_residual(1.1 * omega, 0.0, np.zeros(1), np.ones(1), T)
    assert res["zvd"] < res["zv"] < 0.5 * unshaped
    assert res["zvd"] < 0.05 * unshaped


def test_multi_mode_shaper_cancels_every_mode():
    omegas, zetas = [8.0, 21.0], [0.01, 0.02]
    times, amps = impulses("zv", omegas, zetas)
    assert len(times) == 4
    for w, z in zip(omegas, zetas):
        unshaped = _oscillator_residual(w, z, np.zeros(1), np.ones(1), 0.3)
        assert _oscillator_residual(w, z, times, amps, 0.3) < 1e-4 * unshaped


def test_gain_rule_one_mode_is_2_zeta_sqrt_k_m():
    m, k = 7.5, 500.0
    modes = base_modes(np.array([[m]]), np.array([[k]]), np.array([[1.0]]))
    assert modes.omega[0] == pytest.approx(np.sqrt(k / m), rel=1e-12)
    assert modes.zeta0[0] == pytest.approx(1.0 / (2 * np.sqrt(k * m)), rel=1e-12)
    assert g_b(modes)[0, 0] == pytest.approx(2 * ZETA * np.sqrt(k * m), rel=1e-12)
    assert rule_gains(modes)["k_s"] == pytest.approx(ZETA * np.sqrt(k / m), rel=1e-12)


def test_gain_rule_gives_every_mode_the_target_damping_ratio():
    """Closed-loop base H_b ab + G_b vb + K_b xi = 0: each eigenvalue pair has damping ratio zeta.

    From the state matrix by numpy's eig.
    """
    rng = np.random.default_rng(3)
    A = rng.normal(size=(3, 3))
    H_b = A @ A.T + 3 * np.eye(3)
    B = rng.normal(size=(3, 3))
    K_b = 1e3 * (B @ B.T + np.eye(3))
    G = g_b(base_modes(H_b, K_b, np.zeros((3, 3))), zeta=0.3)
    Hi = np.linalg.inv(H_b)
    S = np.block([[np.zeros((3, 3)), np.eye(3)], [-Hi @ K_b, -Hi @ G]])
    lam = np.linalg.eigvals(S)
    np.testing.assert_allclose(-lam.real / np.abs(lam), 0.3, rtol=1e-9)
    np.testing.assert_allclose(np.sort(np.abs(lam))[::2], np.sqrt(np.sort(np.linalg.eigvals(Hi @ K_b).real)), rtol=1e-9)


def test_paper_3r_rule_is_close_to_the_papers_gain():
    """The rule at zeta = 0.3 on paper-3r at the paper's start gives G_b = 2 zeta sqrt(K_b (m_base + m_arm))."""
    s = load_scenario("paper-fast").replace(controller="pinv-bvs-sd-zvd", G_b=None)
    r = simulate(s.replace(settle=0.0, duration=0.01))
    robot = paper_3r()
    mass = robot.planar.base_mass + robot.planar.link_masses.sum()
    assert r.info.G_b[0, 0] == pytest.approx(2 * ZETA * np.sqrt(robot.K_b[0, 0] * mass), rel=1e-9)
    assert r.info.gains["k_s"] == pytest.approx(ZETA * np.sqrt(robot.K_b[0, 0] / mass), rel=1e-9)


def _composite_reference(J, H_bm, vb, dq, w, G_b, rho, k_s):
    """rns-composite's ddq by numpy lstsq on [H_n; lambda I] beta = [G_b vb - H_bm J^+ w; lambda beta_0]."""
    m, n = J.shape
    U = np.linalg.svd(J)[2][m:].T
    Hn = H_bm @ U
    lam = rho * np.linalg.norm(H_bm)
    Jp = np.linalg.pinv(J)
    A = np.vstack([Hn, lam * np.eye(n - m)])
    b = np.concatenate([G_b @ vb - H_bm @ Jp @ w, -lam * k_s * U.T @ dq])
    return Jp @ w + U @ np.linalg.lstsq(A, b, rcond=None)[0]


def _composite(J, H_bm, H_m, vb, dq, G_b, rho, k_s):
    law = get_controller("rns-composite")
    return law.resolve(
        control_input(J, H_bm, H_m, vb, dq), control_params(law, G_b, 1e4, 0.0, {"rho": rho, "k_s": k_s})
    )


def test_rns_composite_is_its_damped_least_squares_and_tracks_the_tip(planar_robot):
    rng = np.random.default_rng(61)
    G_b = 30.0 * np.eye(planar_robot.k)
    for x in random_states(planar_robot, 10, seed=62):
        J, H_bm, H_m, vb, dq = blocks(planar_robot, x)
        L, r, *_ = _composite(J, H_bm, H_m, vb, dq, G_b, 0.2, 2.0)
        w = rng.normal(size=planar_robot.m)
        ddq = L @ w + r
        np.testing.assert_allclose(ddq, _composite_reference(J, H_bm, vb, dq, w, G_b, 0.2, 2.0), atol=1e-9)
        np.testing.assert_allclose(J @ ddq, w, atol=1e-9)


def test_rns_composite_is_reactionless_plus_damping_when_undamped():
    """rho -> 0 away from det J_vs = 0: H_bm ddq = G_b vb.

    Nenchev's composite property: the tip's reaction cancelled.
    """
    robot = paper_3r()
    rng = np.random.default_rng(63)
    checked = 0
    for x in random_states(robot, 20, seed=64):
        J, H_bm, H_m, vb, dq = blocks(robot, x)
        if abs(np.linalg.det(np.vstack([J, H_bm]))) < 1e-3:
            continue
        L, r, *_ = _composite(J, H_bm, H_m, vb, dq, 30.0 * np.eye(1), 1e-7, 0.0)
        w = rng.normal(size=2)
        np.testing.assert_allclose(H_bm @ (L @ w + r), 30.0 * vb, rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(H_bm @ L, 0.0, atol=1e-6)  # the tip motion alone is reactionless
        checked += 1
    assert checked >= 10


def test_exactly_one_recommended_controller():
    entries = catalogue()["controllers"]
    assert sum(e["recommended"] for e in entries) == 1
    assert json.loads(json.dumps(entries))  # the --json form


RECOMMENDED = next(n for n, law in controllers().items() if law.recommended)


def _run(name, controller, plant="pinocchio", **changes):
    return simulate(load_scenario(name).replace(controller=controller, plant=plant, **changes)).summary()


@pytest.mark.parametrize(
    "name,plant",
    [("paper-fast", "pinocchio"), ("paper-fast", "mujoco"), ("paper-slow", "pinocchio"), ("planar-4r-xy", "pinocchio")],
)
def test_recommended_meets_the_targets(name, plant):
    """Complete, tip within 1 mm of the path, residual <= 50 % of pinv's; on paper-fast peak <= 60 % of pinv-vs's."""
    best = _run(name, RECOMMENDED, plant)
    ref = _run(name, "pinv", plant)
    assert best["completed"]
    assert best["max_path_error_m"] <= 1e-3
    assert best["residual_base_vibration_m"] <= 0.5 * ref["residual_base_vibration_m"]
    if name == "paper-fast":
        assert best["peak_base_vibration_m"] <= 0.6 * _run(name, "pinv-vs", plant)["peak_base_vibration_m"]


def test_recommended_meets_the_targets_with_the_rules_g_b_on_the_papers_scenario():
    """paper-fast sets the paper's g_b = 30; with the rule's G_b instead the targets hold too."""
    best = _run("paper-fast", RECOMMENDED, G_b=None)
    assert best["completed"] and best["max_path_error_m"] <= 1e-3
    assert best["residual_base_vibration_m"] <= 0.5 * _run("paper-fast", "pinv")["residual_base_vibration_m"]
    assert best["peak_base_vibration_m"] <= 0.6 * _run("paper-fast", "pinv-vs")["peak_base_vibration_m"]
