"""The paper's control law, eqs. (15)-(20), written out again in numpy around Pinocchio's own functions.

An independent implementation of ``pinv-vs`` (and of ``pinv``, its b_b = 0 case) to hold the compiled control
step against: the matrices from ``pinocchio.crba``, ``nonLinearEffects`` and the tip frame's Jacobian and
classical acceleration (not flexbase's terms), the paper's quintic line for the reference (not flexbase's), the
null-space vector n_b = det(J_vs) J_vs^-1 [0; I] of eqs. (11)-(14), eq. (17)'s a_ref, eq. (18)'s joint
acceleration with the base acceleration of SPEC section 3 (the base row of eq. (1) and eq. (18) solved
together), eq. (20)'s torque.  Compared at seeded random states and times with ``flexbase.Controller.step``.
"""

import numpy as np
import pinocchio as pin
import pytest

import flexbase
from flexbase.dynamics.pinocchio import build_pinocchio


def _quintic_line(p0, d, T, t):
    s = min(max(t / T, 0.0), 1.0)
    sig = 10 * s**3 - 15 * s**4 + 6 * s**5
    ds = (30 * s**2 - 60 * s**3 + 30 * s**4) / T if 0 < s < 1 else 0.0
    dds = (60 * s - 180 * s**2 + 120 * s**3) / T**2 if 0 < s < 1 else 0.0
    return p0 + sig * d, ds * d, dds * d


def _paper_torque(pm, scenario, p0, t, x, switch=True):
    """eq. (20) at time t [s] and state x (2 nv,); ``switch``: b_b = 1/det J_vs while |b_b| <= threshold, else 0."""
    model, data = pm.model, pm.data
    k, n = scenario.robot.k, scenario.robot.n
    nv = k + n
    qpos, v = x[:nv], x[nv:]
    M = pin.crba(model, data, qpos)
    M = np.triu(M) + np.triu(M, 1).T
    h = pin.nonLinearEffects(model, data, qpos, v)
    pin.forwardKinematics(model, data, qpos, v, np.zeros(nv))
    pin.updateFramePlacements(model, data)
    frame = pin.LOCAL_WORLD_ALIGNED
    m = len(p0)
    Jt = pin.computeFrameJacobian(model, data, qpos, pm.tip_id, frame)[:m]
    drift = pin.getFrameClassicalAcceleration(model, data, pm.tip_id, frame).linear[:m]
    tip = data.oMf[pm.tip_id].translation[:m]
    H_b, H_bm, H_m = M[:k, :k], M[:k, k:], M[k:, k:]
    J_b, J = Jt[:, :k], Jt[:, k:]
    xi, vb, dq = x[:k], v[:k], v[k:]
    pd, vd, ad = _quintic_line(p0, scenario.displacement, scenario.duration, t)
    a_ref = ad + scenario.kv * (vd - Jt @ v) + scenario.kp * (pd - tip)  # eq. (17)
    J_vs = np.vstack([J, H_bm])  # eq. (6)
    det = np.linalg.det(J_vs)
    n_b = det * np.linalg.inv(J_vs)[:, m:]  # J n_b = 0, H_bm n_b = det(J_vs) I: eqs. (11)-(14)
    b_b = 1.0 / det if switch and abs(1.0 / det) <= scenario.b_b_threshold else 0.0
    r = b_b * n_b @ scenario.G_b @ vb
    Jp = np.linalg.pinv(J)
    # eq. (18): ddq = J^+ (a_ref - J'v - J_b ab) + r, with the base row of eq. (1):
    # H_b ab + H_bm ddq + c_b + D_b vb + K_b xi = 0  ->  one linear system in (ab, ddq)
    A = np.block([[H_b, H_bm], [Jp @ J_b, np.eye(n)]])
    rhs = np.concatenate([-h[:k] - scenario.robot.D_b @ vb - scenario.robot.K_b @ xi, Jp @ (a_ref - drift) + r])
    ab, ddq = np.split(np.linalg.solve(A, rhs), [k])
    return H_m @ ddq + H_bm.T @ ab + scenario.robot.D_m * dq + h[k:], det  # eq. (20)


# J_vs square (k = n - m: 1 = 3 - 2, 4 = 7 - 3); the xArm's |det J_vs| is ~1e-8 (kg m^2 rows): a threshold that
# lets the term act
@pytest.mark.parametrize("name, threshold", [("paper-fast", 1.0e4), ("xarm7-mount-line", 1.0e12)])
@pytest.mark.parametrize("controller", ["pinv-vs", "pinv"])
def test_compiled_step_is_the_papers_law(name, threshold, controller):
    scenario = flexbase.load_scenario(name)
    G_b = 30.0 * np.eye(scenario.robot.k) if scenario.G_b is None else scenario.G_b  # the gain rule's not needed
    # the law's torque, not saturated at the URDF's effort (the loop's [limits] default; random states need more)
    scenario = scenario.replace(controller=controller, G_b=G_b, b_b_threshold=threshold, limits={"torque": "none"})
    robot = scenario.robot
    k, n = robot.k, robot.n
    pm = build_pinocchio(robot)
    x0 = np.concatenate([scenario.xi0, scenario.q0, scenario.vb0, np.zeros(n)])
    pin.framesForwardKinematics(pm.model, pm.data, x0[: k + n])
    p0 = pm.data.oMf[pm.tip_id].translation[: robot.m].copy()
    ctrl = flexbase.Controller.from_scenario(scenario)
    rng = np.random.default_rng(17)
    on = 0
    for _ in range(12):
        t = rng.uniform(0.0, scenario.t_total)
        x = x0 + np.concatenate([rng.uniform(-0.01, 0.01, k), rng.uniform(-0.3, 0.3, n), rng.uniform(-0.2, 0.2, k),
                                 rng.uniform(-1.0, 1.0, n)])
        ctrl.reset()
        tau = ctrl.step(t, x[:k], x[k : k + n], x[k + n : 2 * k + n], x[2 * k + n :])
        ref, det = _paper_torque(pm, scenario, p0, t, x, switch=controller == "pinv-vs")
        on += abs(1.0 / det) <= scenario.b_b_threshold
        np.testing.assert_allclose(tau, ref, rtol=1e-8, atol=1e-8 * np.abs(ref).max())
    assert on >= 3  # the vibration-suppression term was on in several of the states
