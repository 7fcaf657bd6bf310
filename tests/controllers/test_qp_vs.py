"""``qp-vs`` (issue 11 part 1): the vibration-suppression QP with joint torque limits.

References independent of the code: numpy's least squares over a null-space basis of scipy's (no limit),
the exact optimum of the same problem over the joint accelerations with the tip task as an equality constraint
and the limits as hard bounds, found by enumerating the active sets and solving each one's KKT system (limits
active; no iterative solver, so nothing depends on a convergence test), Pinocchio's terms for the matrices;
closed loop on paper-fast and on xarm7-mount-line with gravity.
"""

import itertools

import numpy as np
import pytest
from conftest import control_input, random_states
from scipy.linalg import null_space

from flexbase.controllers import control_params, get_controller
from flexbase.dynamics.pinocchio import build_pinocchio, pinocchio_terms
from flexbase.loop.scenario import load_scenario
from flexbase.loop.simulate import simulate
from flexbase.robots.model import paper_3r

RHO, K_S = 0.2, 1.5
QP = get_controller("qp-vs")


def robots():
    return {"paper-3r": paper_3r(), "xarm7-mount": load_scenario("xarm7-mount-line").robot}


@pytest.fixture(scope="module", params=["paper-3r", "xarm7-mount"])
def case(request):
    """(robot, ControlInput builder at random states with a random task and base acceleration, G_b)."""
    robot = robots()[request.param]
    model = build_pinocchio(robot)
    rng = np.random.default_rng(11)
    k, n, m = robot.k, robot.n, robot.m
    inputs = []
    for x in random_states(robot, 4, seed=5):
        if request.param == "xarm7-mount":  # moderate joint angles about the scenario's start: a regular J
            x[k : k + n] = load_scenario("xarm7-mount-line").q0 + rng.uniform(-0.3, 0.3, n)
            x[:k] = 0.0
        M, nle, Jt, *_ = pinocchio_terms(x, model)
        ab = rng.normal(0.0, 0.5, k)
        dq = x[robot.nv + k :]
        tau_0 = M[:k, k:].T @ ab + robot.D_m * dq + nle[k:]
        inputs.append(dict(J=Jt[:, k:], H_bm=M[:k, k:], H_m=M[k:, k:], vb=x[robot.nv : robot.nv + k], dq=dq,
                           xi=x[:k], q=x[k : k + n], w=rng.normal(0.0, 1.0, m), tau_0=tau_0))
    G_b = 40.0 * np.eye(k) * np.mean(np.abs(inputs[0]["H_bm"]))  # a gain whose torque the limits can bite on
    return robot, inputs, G_b


def _resolve(d, G_b, tau_max):
    out = QP.resolve(control_input(d["J"], d["H_bm"], d["H_m"], d["vb"], d["dq"], d["xi"], d["q"], d["w"],
                                   d["tau_0"], tau_max),
                     control_params(QP, G_b, 1e9, 0.0, {"rho": RHO, "k_s": K_S}))
    return out.L @ d["w"] + out.r


def _objective(d, G_b):
    """The objective of the module docstring as a function of ddq (given J ddq = w), r = ddq - J^+ w:
    f(ddq) = |H_bm r - G_b vb|^2 + lambda^2 |r + k_s P dq|^2 = |A ddq - b|^2 (A, b returned with f)."""
    J, H_bm = d["J"], d["H_bm"]
    lam = RHO * np.sqrt(np.sum(H_bm**2))
    Jp = np.linalg.pinv(J)
    P = np.eye(J.shape[1]) - Jp @ J
    A = np.vstack([H_bm, lam * np.eye(J.shape[1])])
    b = np.concatenate([G_b @ d["vb"] + H_bm @ Jp @ d["w"], lam * (Jp @ d["w"] - K_S * P @ d["dq"])])
    return (lambda ddq: float(np.sum((A @ ddq - b) ** 2))), A, b


def _exact_optimum(d, G_b, tau_max):
    """argmin f(ddq) s.t. J ddq = w, |H_m ddq + tau_0| <= tau_max, by enumerating the active sets.

    f is strictly convex (lambda > 0), so the optimum is the one point that meets the KKT conditions: for each
    choice of joints at their upper or lower limit, the equality-constrained problem's KKT system is solved;
    the optimum is a solution that meets every limit and whose multipliers have the limits' signs.
    """
    J, H_m, tau_0, w = d["J"], d["H_m"], d["tau_0"], d["w"]
    f, A, b = _objective(d, G_b)
    m, n = J.shape
    Q, c = A.T @ A, A.T @ b
    scale = np.abs(tau_max).max()
    best = None
    for signs in itertools.product((0, 1, -1), repeat=n):
        act = [j for j in range(n) if signs[j]]
        E = np.vstack([J, H_m[act]])
        e = np.concatenate([w, [signs[j] * tau_max[j] - tau_0[j] for j in act]])
        if np.linalg.matrix_rank(E) < E.shape[0]:
            continue
        K = np.block([[Q, E.T], [E, np.zeros((E.shape[0], E.shape[0]))]])
        sol = np.linalg.solve(K, np.concatenate([c, e]))
        ddq, nu = sol[:n], sol[n + m :]
        # stationarity Q ddq - c + E^T nu = 0: a limit s_j (tau_j) <= tau_max_j needs s_j nu_j >= 0
        if np.any(np.abs(H_m @ ddq + tau_0) > tau_max + 1e-9 * scale):
            continue
        if np.any(np.array([signs[j] for j in act]) * nu < -1e-9 * (1.0 + np.abs(nu).max(initial=0.0))):
            continue
        if best is None or f(ddq) < f(best):
            best = ddq
    assert best is not None  # the problem is feasible by construction (beta = 0 meets the limits)
    return best


def test_without_limits_it_is_the_least_squares_solution(case):
    """No limit: ddq = J^+ w + r with r = argmin over null(J) of |H_bm r - G_b vb|^2 + lambda^2 |r + k_s P dq|^2."""
    robot, inputs, G_b = case
    for d in inputs:
        N = null_space(d["J"])
        lam = RHO * np.sqrt(np.sum(d["H_bm"] ** 2))
        P = N @ N.T
        lhs = np.vstack([d["H_bm"] @ N, lam * N])
        rhs = np.concatenate([G_b @ d["vb"], -lam * K_S * P @ d["dq"]])
        ref = np.linalg.pinv(d["J"]) @ d["w"] + N @ np.linalg.lstsq(lhs, rhs, rcond=None)[0]
        ddq = _resolve(d, G_b, np.full(robot.n, np.inf))
        np.testing.assert_allclose(ddq, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())
        # limits that the least-squares solution meets change nothing
        loose = 1.5 * np.abs(d["H_m"] @ ref + d["tau_0"]) + 1e-3
        np.testing.assert_allclose(_resolve(d, G_b, loose), ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


def test_with_limits_it_is_the_constrained_optimum(case):
    """Active limits: the torques H_m ddq + tau_0 meet them, the tip task holds exactly, and ddq is the exact
    optimum of the same problem over ddq (J ddq = w as an equality constraint, the limits as hard bounds)."""
    robot, inputs, G_b = case
    active = 0
    for d in inputs:
        J, H_m, tau_0 = d["J"], d["H_m"], d["tau_0"]
        free = _resolve(d, G_b, np.full(robot.n, np.inf))
        tau_free = H_m @ free + tau_0
        tau_pinv = H_m @ np.linalg.pinv(J) @ d["w"] + tau_0  # feasible: beta = 0
        tau_max = np.maximum(np.abs(tau_pinv), 0.5 * (np.abs(tau_pinv) + np.abs(tau_free)))
        if np.all(np.abs(tau_free) <= tau_max * (1 + 1e-9)):
            continue
        active += 1
        ddq = _resolve(d, G_b, tau_max)
        scale = np.abs(tau_max).max()
        assert np.all(np.abs(H_m @ ddq + tau_0) <= tau_max + 1e-6 * scale)
        np.testing.assert_allclose(J @ ddq, d["w"], atol=1e-9 * np.abs(d["w"]).max())
        f = _objective(d, G_b)[0]
        ref = _exact_optimum(d, G_b, tau_max)
        assert f(ddq) <= f(ref) * (1 + 1e-6) + 1e-12
        # the law's limits hold to the solver's tolerance (1e-9, widened by 1e-9 of the largest bound) where they
        # can all hold, so ddq is the hard optimum to well within this
        np.testing.assert_allclose(ddq, ref, rtol=1e-4, atol=1e-4 * np.abs(ref).max())
        assert f(ddq) > f(free)  # the limits cost vibration suppression
    assert active >= 2


def _saturated(result, limit):
    """Fraction of samples with some joint torque at the limit (the loop's saturation clipped it)."""
    return float(np.mean(np.any(np.abs(result.tau) >= np.asarray(limit) * (1 - 1e-12), axis=1)))


def test_paper_fast_under_a_torque_limit_the_tip_tracks_where_pinv_vs_loses_it():
    """paper-fast, |tau| <= 0.72 N m (pinv needs 0.70, qp-vs without a limit 0.79): pinv-vs's torques ride the
    limit and the tip leaves the path; qp-vs keeps the tip and most of its vibration suppression."""
    base = load_scenario("paper-fast")
    limit = 0.72
    free = simulate(base.replace(controller="qp-vs"))
    assert np.abs(free.tau).max() > 1.05 * limit  # without the limit qp-vs would exceed it
    pinv = simulate(base.replace(controller="pinv", torque_limit=limit))
    assert _saturated(pinv, limit) == 0.0
    runs = {c: simulate(base.replace(controller=c, torque_limit=limit)) for c in ("qp-vs", "pinv-vs")}
    qp, vs = runs["qp-vs"].summary(), runs["pinv-vs"].summary()
    assert qp["completed"] and qp["max_path_error_m"] < 1e-6
    assert vs["max_path_error_m"] > 1e-2 and _saturated(runs["pinv-vs"], limit) > 0.2
    assert _saturated(runs["qp-vs"], limit) < 0.1 * _saturated(runs["pinv-vs"], limit)
    assert qp["residual_base_vibration_m"] < 0.05 * pinv.summary()["residual_base_vibration_m"]


def test_xarm7_mount_with_gravity_under_a_torque_limit_keeps_tip_and_suppression():
    """xarm7-mount-line (gravity on, the gain rule's G_b): joint 1 limited to 0.355 N m, which qp-vs without a
    limit exceeds (0.359 N m); with it the run completes, the tip stays on the path and the residual vibration
    stays below half of pinv's (the torque bound itself: the resolve tests above, with gravity in tau_0)."""
    base = load_scenario("xarm7-mount-line").replace(controller="qp-vs")
    limit = np.array([0.355] + [1e3] * 6)
    free = simulate(base)
    assert np.abs(free.tau[:, 0]).max() > limit[0]
    limited = simulate(base.replace(torque_limit=limit)).summary()
    pinv = simulate(base.replace(controller="pinv")).summary()
    assert limited["completed"] and limited["max_path_error_m"] < 1e-3
    assert limited["residual_base_vibration_m"] < 0.5 * pinv["residual_base_vibration_m"]
