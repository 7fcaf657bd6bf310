"""Controller identities: what each resolve promises, checked on the model's own matrices."""

import numpy as np
import pytest
from conftest import blocks, random_states, resolve

from flexbase.controllers import control_params, controllers
from flexbase.controllers.gain_rule import base_modes
from flexbase.dynamics.linalg import adjugate, det_small
from flexbase.dynamics.pinocchio import build_pinocchio, pinocchio_forward, pinocchio_terms
from flexbase.loop.kernels import make_control_step, position_error
from flexbase.robots.model import paper_3r
from flexbase.structs import LoopConfig

THRESHOLD = 1e4
G = 30.0


def _nonsingular_states(robot, count, seed, min_det=10.0 / THRESHOLD):
    """The ``count`` random states farthest from det J_vs = 0 among 20 x count draws (all beyond ``min_det``)."""
    states = random_states(robot, 20 * count, seed)
    dets = [abs(np.linalg.det(np.vstack(blocks(robot, x)[:2]))) for x in states]
    order = np.argsort(dets)[::-1][:count]
    assert dets[order[-1]] > min_det
    return [states[i] for i in order]


def test_adjugate_identity_including_singular_matrices():
    rng = np.random.default_rng(20)
    for n in (1, 2, 3, 4, 5, 6, 7):
        A = rng.normal(size=(n, n))
        np.testing.assert_allclose(A @ adjugate(A), det_small(A) * np.eye(n), atol=1e-12)
        assert det_small(A) == pytest.approx(np.linalg.det(A), rel=1e-12, abs=1e-14)
        if n > 1:
            A[-1] = A[0] * 2.0  # singular, rank n-1: adj has rank 1 and A adj(A) = 0
            adj = adjugate(A)
            np.testing.assert_allclose(A @ adj, 0.0, atol=1e-12)
            assert np.linalg.matrix_rank(adj) == 1


@pytest.mark.parametrize("name", ["pinv-vs", "pinv", "extended-jacobian", "rns"])
def test_task_acceleration_is_met(planar_robot, name):
    """J ddq equals the demanded task acceleration w for every w (ddq = L w + r)."""
    params = (G * np.eye(planar_robot.k), THRESHOLD)
    rng = np.random.default_rng(21)
    for x in _nonsingular_states(planar_robot, 10, seed=22):
        J, H_bm, H_m, vb, dq = blocks(planar_robot, x)
        L, r, det, b_b, on = resolve(name, J, H_bm, H_m, vb, dq, params)
        w = rng.normal(size=planar_robot.m)
        np.testing.assert_allclose(J @ (L @ w + r), w, atol=1e-9)
        assert det == pytest.approx(np.linalg.det(np.vstack([J, H_bm])), rel=1e-10)


@pytest.mark.parametrize("name", ["pinv-vs", "extended-jacobian", "rns"])
def test_vibration_suppression_term(planar_robot, name):
    """While on, the redundancy term r meets H_bm r = G_b vb inside the null space of J (eq. 5, eq. 16)."""
    G_b = G * np.eye(planar_robot.k)
    params = (G_b, THRESHOLD)
    for x in _nonsingular_states(planar_robot, 10, seed=23):
        J, H_bm, H_m, vb, dq = blocks(planar_robot, x)
        L, r, det, b_b, on = resolve(name, J, H_bm, H_m, vb, dq, params)
        assert on
        if name == "pinv-vs":
            assert b_b == pytest.approx(1.0 / det, rel=1e-12)
            np.testing.assert_allclose(J @ r, 0.0, atol=1e-10)
        np.testing.assert_allclose(H_bm @ (r - L @ (J @ r)), G_b @ vb, atol=1e-9)
        if name != "pinv-vs":  # the whole acceleration meets the constraint: H_bm ddq = G_b vb for w = 0
            np.testing.assert_allclose(H_bm @ r, G_b @ vb, atol=1e-9)


def test_pinv_vs_switches_off_inside_threshold():
    robot = paper_3r()
    # find a configuration with |det J_vs| just below 1/threshold along q3 by bisection on the sign change
    q = np.array([0.0, 0.5, 0.5])
    x = lambda q3: np.concatenate([[0.0], [q[0], q[1], q3], [0.01], [0.0, 0.0, 0.0]])  # noqa: E731
    det = lambda q3: np.linalg.det(np.vstack(blocks(robot, x(q3))[:2]))  # noqa: E731
    grid = np.linspace(-3, 3, 601)
    signs = np.sign([det(g) for g in grid])
    i = int(np.flatnonzero(signs[:-1] * signs[1:] < 0)[0])
    lo, hi = grid[i], grid[i + 1]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if np.sign(det(mid)) != np.sign(det(lo)) else (mid, hi)
    params = (G * np.eye(1), THRESHOLD)
    J, H_bm, H_m, vb, dq = blocks(robot, x(lo))
    L, r, d, b_b, on = resolve("pinv-vs", J, H_bm, H_m, vb, dq, params)
    assert abs(d) < 1.0 / THRESHOLD
    assert not on and b_b == 0.0
    np.testing.assert_allclose(r, 0.0)


def test_extended_jacobian_and_singularity_consistent_agree_away_from_singularities(planar_robot):
    """b = det/(det^2+eps^2) differs from 1/det by the factor 1/(1 + eps^2/det^2)."""
    params = (G * np.eye(planar_robot.k), THRESHOLD)
    eps = 1.0 / THRESHOLD
    for x in _nonsingular_states(planar_robot, 10, seed=24):
        J, H_bm, H_m, vb, dq = blocks(planar_robot, x)
        ext = resolve("extended-jacobian", J, H_bm, H_m, vb, dq, params)
        sc = resolve("singularity-consistent", J, H_bm, H_m, vb, dq, params)
        bound = 2 * eps**2 / ext[2] ** 2
        np.testing.assert_allclose(sc[0], ext[0], rtol=bound, atol=1e-12)
        np.testing.assert_allclose(sc[1], ext[1], rtol=bound, atol=1e-12)


def test_singularity_consistent_stays_bounded_at_the_singularity():
    robot = paper_3r()
    params = (G * np.eye(1), THRESHOLD)
    rng = np.random.default_rng(25)
    J, H_bm, H_m, vb, dq = blocks(robot, random_states(robot, 1, seed=26)[0])
    # make J_vs exactly singular: H_bm in the row space of J
    H_sing = (rng.normal(size=2) @ J)[None, :]
    L, r, det, b_b, on = resolve("singularity-consistent", J, H_sing, H_m, vb, dq, params)
    assert det == pytest.approx(0.0, abs=1e-14)
    assert np.all(np.isfinite(L)) and np.all(np.isfinite(r))
    assert abs(b_b) <= THRESHOLD / 2 + 1e-9


def _tip_acceleration_against_eq_17(law, scale_of=lambda det: 1.0):
    """Close the loop once on paper-3r at 5 states: the plant's tip acceleration, less its passive part, equals
    ``scale_of(det J_vs)`` times eq. (17)'s a_ref less the same passive part."""
    robot = paper_3r()
    pm = build_pinocchio(robot)

    def fixed_reference(t, z, terms, k, ref_p):  # the reference (p, v, a) given, whatever the time
        return ref_p[0], ref_p[1], ref_p[2], z

    step = make_control_step(pinocchio_terms, law.resolve, position_error, fixed_reference, False)
    modes = base_modes(
        pinocchio_terms(np.zeros(2 * robot.nv), pm).M[:1, :1], robot.K_b, robot.D_b
    )  # gains left to the rule
    params = control_params(law, G * np.eye(1), THRESHOLD, 0.0, modes=modes)
    kp, kv = np.full(2, 2e4), np.full(2, 200.0)
    cfg = LoopConfig(
        dt=1e-3,
        k=1,
        kp=kp,
        kv=kv,
        K_b=robot.K_b,
        D_b=robot.D_b,
        D_m=robot.D_m,
        tau_max=np.full(3, np.inf),
        q_min=np.full(3, -np.inf),
        q_max=np.full(3, np.inf),
        dq_max=np.full(3, np.inf),
        stop_at_limit=False,
        qd_max=1e3,
        measured=False,
        noise=np.zeros((1, 2)),
        samples=1,
        log_stride=1,
    )
    for x in _nonsingular_states(robot, 5, seed=27):
        terms = pinocchio_terms(x, pm)
        ref = (terms.tip + 1e-3, np.array([0.1, -0.2]), np.array([0.5, 0.3]))
        tau = step(0.0, x, np.zeros(2), np.zeros(1), np.zeros(1), cfg, pm, params, ref).tau
        acc = pinocchio_forward(x, tau, pm)
        Jt, Jtdv, tip = terms[2], terms[3], terms[4]
        a_ref = ref[2] + kv * (ref[1] - Jt @ x[4:]) + kp * (ref[0] - tip)
        scale = scale_of(np.linalg.det(np.vstack([Jt[:, 1:], terms[0][:1, 1:]])))
        # tip acceleration not produced by the arm's joint accelerations: velocity products and base motion
        passive = Jtdv + Jt[:, :1] @ acc[:1]
        tip_acc = Jt @ acc + Jtdv
        np.testing.assert_allclose(tip_acc - passive, scale * (a_ref - passive), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("name", [n for n, law in controllers().items()
                                  if law.kind == "acceleration" and law.tracks_exactly])
def test_torque_realises_the_commanded_tip_acceleration(name):
    """Every controller that declares ``tracks_exactly``: closing the loop once with the model-predicted base
    acceleration, the plant's tip acceleration equals eq. (17)."""
    _tip_acceleration_against_eq_17(controllers()[name])


def test_singularity_consistent_realises_a_scaled_tip_acceleration():
    """It does not track exactly (it declares so): it realises the part of eq. (17) that does not come from the
    base's and the arm's motion scaled by s = det^2 / (det^2 + eps^2) (its b_m = det / (det^2 + eps^2) times
    J n_m = det w)."""
    law = controllers()["singularity-consistent"]
    assert not law.tracks_exactly
    _tip_acceleration_against_eq_17(law, lambda det: det**2 / (det**2 + (1.0 / THRESHOLD) ** 2))


def test_extended_jacobian_at_an_exact_singularity_gives_a_non_finite_map():
    """No exception from inside the compiled code: the simulator's non-finite-torque check ends such a run."""
    J = np.array([[0.5, 0.25, 0.0], [0.0, 0.5, 0.25]])
    H_sing = np.array([[0.5, 0.75, 0.25]])  # the sum of J's rows: det J_vs is exactly 0 in floating point
    L, r, det, b_b, on = resolve(
        "extended-jacobian", J, H_sing, np.eye(3), np.array([0.1]), np.zeros(3), (G * np.eye(1), THRESHOLD)
    )
    assert det == 0.0
    assert not (np.all(np.isfinite(L)) and np.all(np.isfinite(r)))
