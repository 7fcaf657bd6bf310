"""Pinocchio's terms of eq. (1) against MuJoCo, finite differences, an analytic case and energy."""

import numpy as np
import pytest
from conftest import random_states

from flexbase.dynamics.pinocchio import build_pinocchio, pinocchio_forward, pinocchio_terms
from flexbase.plants.mujoco_model import build_mujoco, mass_and_bias
from flexbase.plants.rk4 import make_rk4, rk4_params
from flexbase.robots.model import paper_3r


def test_mass_matrix_and_bias_match_mujoco(planar_robot):
    pm = build_pinocchio(planar_robot)
    mm = build_mujoco(planar_robot, 1e-3)
    for x in random_states(planar_robot, 20, seed=1):
        M, nle = pinocchio_terms(x, pm)[:2]
        M_mj, bias_mj = mass_and_bias(mm, x)
        np.testing.assert_allclose(M, M_mj, rtol=0, atol=1e-9)
        np.testing.assert_allclose(nle, bias_mj, rtol=0, atol=1e-9)


def test_aba_agrees_with_mass_matrix_and_bias(planar_robot):
    """ABA (forward) against CRBA + RNEA: M a = tau_full - nle."""
    pm = build_pinocchio(planar_robot)
    rng = np.random.default_rng(2)
    k = planar_robot.k
    for x in random_states(planar_robot, 10, seed=3):
        tau = rng.normal(size=planar_robot.n)
        a = pinocchio_forward(x, tau, pm)
        M, nle = pinocchio_terms(x, pm)[:2]
        nv = planar_robot.nv
        passive = -np.concatenate(
            [planar_robot.K_b @ x[:k] + planar_robot.D_b @ x[nv : nv + k], planar_robot.D_m * x[nv + k :]]
        )
        np.testing.assert_allclose(M @ a, passive + np.concatenate([np.zeros(k), tau]) - nle, atol=1e-9)


def _fd(f, x, h=1e-6):
    """Central finite difference of f at x along each coordinate: (out, len(x))."""
    cols = []
    for i in range(len(x)):
        e = np.zeros_like(x)
        e[i] = h
        cols.append((np.asarray(f(x + e)) - np.asarray(f(x - e))) / (2 * h))
    return np.stack(cols, axis=-1)


def test_jacobians_and_drifts_match_finite_differences(planar_robot):
    pm = build_pinocchio(planar_robot)
    nv = planar_robot.nv
    for x in random_states(planar_robot, 5, seed=4):
        q, v = x[:nv], x[nv:]
        terms = lambda qq, vv=v: pinocchio_terms(np.concatenate([qq, vv]), pm)  # noqa: E731
        M, nle, Jt, Jtdv, tip, com, Jc, Jcdv = terms(q)
        np.testing.assert_allclose(Jt, _fd(lambda qq, terms=terms: terms(qq)[4], q), atol=1e-7)
        np.testing.assert_allclose(Jc, _fd(lambda qq, terms=terms: terms(qq)[5], q), atol=1e-7)
        # d/dt (J) v along the motion q(t) = q + t v
        # J'v = sum_l (dJ/dq_l v_l) v
        np.testing.assert_allclose(
            Jtdv, np.einsum("ail,l,i->a", _fd(lambda qq, terms=terms: terms(qq)[2], q), v, v), atol=1e-6
        )
        np.testing.assert_allclose(
            Jcdv, np.einsum("ail,l,i->a", _fd(lambda qq, terms=terms: terms(qq)[6], q), v, v), atol=1e-6
        )


def test_bias_forces_match_lagrangian_finite_differences(planar_robot):
    """c(q, v) = Mdot v - d/dq (v^T M v / 2), both by finite differences of the mass matrix."""
    pm = build_pinocchio(planar_robot)
    nv = planar_robot.nv
    for x in random_states(planar_robot, 5, seed=5):
        q, v = x[:nv], x[nv:]
        mass = lambda qq, v=v: pinocchio_terms(np.concatenate([qq, v]), pm)[0]  # noqa: E731
        dM = _fd(mass, q)  # (nv, nv, nv): dM[i, j, l] = dM_ij / dq_l
        Mdot_v = np.einsum("ijl,l,j->i", dM, v, v)
        grad_T = 0.5 * np.einsum("ijl,i,j->l", dM, v, v)
        np.testing.assert_allclose(pinocchio_terms(x, pm)[1], Mdot_v - grad_T, atol=1e-6)


def test_paper_3r_analytic_blocks():
    """H_b is the whole mass on the x slide; H_bm is the arm's x-momentum per joint rate (mass times CoM Jacobian)."""
    robot = paper_3r()
    pm = build_pinocchio(robot)
    for x in random_states(robot, 5, seed=6):
        M, _, _, _, _, com, Jc, _ = pinocchio_terms(x, pm)
        assert M[0, 0] == pytest.approx(5.0 + 1.0 + 1.0 + 0.5, abs=1e-12)
        np.testing.assert_allclose(M[0, 1:], 2.5 * Jc[0, 1:], atol=1e-12)
        q1, q2, q3 = x[1:4]
        # tip of the 3R arm (SPEC section 2) from elementary geometry, with the base offset along x
        tip = np.array([x[0] + 0.4 * np.cos(q1) + 0.3 * np.cos(q1 + q2) + 0.2 * np.cos(q1 + q2 + q3),
                        0.4 * np.sin(q1) + 0.3 * np.sin(q1 + q2) + 0.2 * np.sin(q1 + q2 + q3)])
        np.testing.assert_allclose(pinocchio_terms(x, pm)[4], tip, atol=1e-12)


def _energy(robot, pm, x):
    nv = robot.nv
    M = pinocchio_terms(x, pm)[0]
    return 0.5 * x[nv:] @ M @ x[nv:] + 0.5 * x[:robot.k] @ robot.K_b @ x[:robot.k]


def test_energy_conserved_without_damping_or_torque():
    robot = paper_3r()
    undamped = type(robot)(
        name="undamped", k=1, n=3, task="position-2d", K_b=robot.K_b, D_b=0.0, D_m=0.0, planar=robot.planar
    )
    pm = build_pinocchio(undamped)
    step = make_rk4(pinocchio_forward, False)
    x = random_states(undamped, 1, seed=7)[0]
    e0 = _energy(undamped, pm, x)
    drift = 0.0
    params = rk4_params(pm, 4, 1)
    for _ in range(int(round(2.0 / 1e-4))):
        x, _ = step(x, np.zeros(3), 1e-4, params)
        drift = max(drift, abs(_energy(undamped, pm, x) - e0) / e0)
    assert drift < 1e-6


def test_energy_never_rises_with_damping():
    robot = paper_3r()
    pm = build_pinocchio(robot)
    step = make_rk4(pinocchio_forward, False)
    x = random_states(robot, 1, seed=8)[0]
    energies = [_energy(robot, pm, x)]
    params = rk4_params(pm, 4, 1)
    for _ in range(2000):
        x, _ = step(x, np.zeros(3), 1e-3, params)
        energies.append(_energy(robot, pm, x))
    rises = np.diff(energies)
    # RK4's local error at 1 ms is far below the dissipated power per step
    assert rises.max() <= 1e-9 * energies[0]
    assert energies[-1] < 0.9 * energies[0]
