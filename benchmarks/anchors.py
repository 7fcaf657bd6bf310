"""Hand-written closed loops that flexbase's speed is measured against (issue 9).

Each is what a user would write without flexbase: the paper's ``pinv-vs``
law (eqs. 16-20, the model-predicted base acceleration solved exactly, the
generalised null-space term P (H_bm P)^+ G_b vb where J_vs is not square) in
plain numpy, around

- :func:`pinocchio_loop`: Pinocchio's CRBA, NLE, frame Jacobian and classical
  acceleration for the terms and RK4 by ``pin.aba`` for the plant;
- :func:`mujoco_loop`: MuJoCo's mass matrix, bias forces and site Jacobians
  for the terms and MuJoCo's RK4 for the plant (the hand-written MJCF of
  ``examples/mujoco_own_model.py``, i.e. ``paper-3r``).

Both return the loop's wall time and the logged base deflection, so the
benchmark can check that the anchor ran the same experiment as flexbase.
"""

from __future__ import annotations

import importlib.util
import time
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from flexbase.dynamics.pinocchio import build_pinocchio, pinocchio_forward, pinocchio_terms


def _quintic(t, T, p0, d):
    s = min(max(t / T, 0.0), 1.0)
    sig = 10 * s**3 - 15 * s**4 + 6 * s**5
    ds = (30 * s**2 - 60 * s**3 + 30 * s**4) / T if t < T else 0.0
    dds = (60 * s - 180 * s**2 + 120 * s**3) / T**2 if t < T else 0.0
    return p0 + sig * d, ds * d, dds * d


def _pinv_vs_torque(M, nle, Jt, Jtdv, tip, x, k, ref, scenario, robot, G_b):
    """The paper's law in numpy, switched off while |b_b| = 1 / vol(J_vs) exceeds the threshold."""
    nv = M.shape[0]
    v = x[nv:]
    vb, dq = v[:k], v[k:]
    H_b, H_bm, H_m = M[:k, :k], M[:k, k:], M[k:, k:]
    J_b, J = Jt[:, :k], Jt[:, k:]
    pd, vd, ad = ref
    a_ref = ad + scenario.kv * (vd - Jt @ v) + scenario.kp * (pd - tip)
    Jp = np.linalg.pinv(J)
    P = np.eye(J.shape[1]) - Jp @ J
    vol = np.prod(np.linalg.svd(np.vstack([J, H_bm]), compute_uv=False))
    r = (
        P @ np.linalg.pinv(H_bm @ P) @ (G_b @ vb)
        if vol * scenario.b_b_threshold >= 1.0
        else np.zeros(J.shape[1])
    )
    A = Jp @ (a_ref - Jtdv) + r
    B = Jp @ J_b
    ab = np.linalg.solve(H_b - H_bm @ B, -nle[:k] - robot.D_b @ vb - robot.K_b @ x[:k] - H_bm @ A)
    ddq = A - B @ ab
    return H_m @ ddq + H_bm.T @ ab + robot.D_m * dq + nle[k:]


def pinocchio_loop(scenario, G_b) -> tuple[float, np.ndarray]:
    """``scenario`` (pinv-vs, gain ``G_b`` (k, k) [kg/s]) closed by hand around Pinocchio.

    Returns (loop wall time [s], xi (N, k)).
    """
    robot = scenario.robot
    pm = build_pinocchio(robot)
    model, data = pm.model, pm.data
    k, nv = robot.k, robot.nv
    dt = scenario.dt
    steps = int(round(scenario.t_total / dt)) + 1
    x = np.concatenate([scenario.xi0, scenario.q0, scenario.vb0, np.zeros(robot.n)])
    p0 = pinocchio_terms(x, pm).tip
    log = np.zeros((steps, k))
    start = time.perf_counter()
    for i in range(steps):
        q, v = x[:nv], x[nv:]
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        nle = pin.nonLinearEffects(model, data, q, v)
        pin.forwardKinematics(model, data, q, v, np.zeros(nv))
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        Jt = pin.getFrameJacobian(model, data, pm.tip_id, pin.LOCAL_WORLD_ALIGNED)[:3]
        Jtdv = pin.getFrameClassicalAcceleration(model, data, pm.tip_id, pin.LOCAL_WORLD_ALIGNED).linear
        tip = data.oMf[pm.tip_id].translation
        ref = _quintic(i * dt, scenario.duration, p0, scenario.displacement)
        tau = _pinv_vs_torque(M, nle, Jt, Jtdv, tip, x, k, ref, scenario, robot, G_b)
        log[i] = x[:k]
        k1 = np.concatenate([x[nv:], pinocchio_forward(x, tau, pm)])
        k2x = x + 0.5 * dt * k1
        k2 = np.concatenate([k2x[nv:], pinocchio_forward(k2x, tau, pm)])
        k3x = x + 0.5 * dt * k2
        k3 = np.concatenate([k3x[nv:], pinocchio_forward(k3x, tau, pm)])
        k4x = x + dt * k3
        k4 = np.concatenate([k4x[nv:], pinocchio_forward(k4x, tau, pm)])
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return time.perf_counter() - start, log


def _example():
    path = Path(__file__).resolve().parents[1] / "examples" / "mujoco_own_model.py"
    spec = importlib.util.spec_from_file_location("mujoco_own_model", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def mujoco_loop(scenario, G_b) -> tuple[float, np.ndarray]:
    """``paper-slow``-like ``scenario`` (pinv-vs, paper-3r, gain ``G_b`` (1, 1) [kg/s]) closed by hand on MuJoCo.

    Returns (loop wall time [s], xi (N, 1)).
    """
    model = mujoco.MjModel.from_xml_string(_example().MJCF)
    data = mujoco.MjData(model)
    data.qpos[1:] = scenario.q0
    robot = scenario.robot
    k, nv = 1, model.nv
    dt = scenario.dt
    steps = int(round(scenario.t_total / dt)) + 1
    site = model.site("tip").id
    mujoco.mj_forward(model, data)
    p0 = data.site_xpos[site][:2].copy()
    M = np.zeros((nv, nv))
    jacp, jacp_dot = np.zeros((3, nv)), np.zeros((3, nv))
    log = np.zeros((steps, k))
    start = time.perf_counter()
    for i in range(steps):
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, M)
        mujoco.mj_jacSite(model, data, jacp, None, site)
        mujoco.mj_jacDot(model, data, jacp_dot, None, data.site_xpos[site], model.site_bodyid[site])
        x = np.concatenate([data.qpos, data.qvel])
        Jt, Jtdv = jacp[:2], jacp_dot[:2] @ data.qvel
        ref = _quintic(i * dt, scenario.duration, p0, scenario.displacement)
        tau = _pinv_vs_torque(M, data.qfrc_bias, Jt, Jtdv, data.site_xpos[site][:2], x, k, ref, scenario, robot, G_b)
        log[i] = data.qpos[:k]
        data.qfrc_applied[k:] = tau
        mujoco.mj_step(model, data)
    return time.perf_counter() - start, log
