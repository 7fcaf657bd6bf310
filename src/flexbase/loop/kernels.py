"""The compiled kernels of the closed loop: the sampled control law, the loop, the controller object's call.

Each template below is written once and calls collaborators that are chosen at run time; the binders next to
it (:func:`make_control_step`, :func:`make_loop`, :func:`make_call`) bind them with
:func:`flexbase._jit.specialize`, compiled (numba, cached on disk per combination) or as Python.  The names
bound, and what binds them:

============== ============================================================ =====================
name           what it is                                                   bound by
============== ============================================================ =====================
terms_fn       ``terms(x, model_p) -> Terms`` (:mod:`flexbase.dynamics`)    make_control_step
resolve        the controller's ``resolve(inp, p) -> ControlOutput``        make_control_step
torque         the controller's ``torque(inp, p) -> TorqueOutput``          make_torque_step
task_error     :func:`position_error` or :func:`pose_error`                 make_control_step
ref_fn         a reference ``ref(t, z, terms, k, params)``                  make_control_step, make_torque_step
control_step   a :func:`make_control_step` or :func:`make_torque_step`      make_loop, make_call
               result
plant_fn       ``step(x, tau, dt, plant_p) -> (x_next, acc)`` (plants)      make_loop
model_params   ``Model.with_work`` or :func:`_only`                         make_call
ctrl_params    the controller's parameters' class (``ControlParams``)       make_call
============== ============================================================ =====================

This module imports only compiled code (its cache key, :func:`flexbase._cache.dependencies`, is what it imports).
"""

from __future__ import annotations

import numpy as np

from .._jit import jit, specialize, unbound
from ..dynamics.linalg import all_finite, det_jvs, exp3, inv_small, log3, max_abs, mm, mv
from ..structs import ControlInput, ControlOutput, ControlStep, LoopConfig, LoopState, TorqueInput

terms_fn = resolve = torque = task_error = ref_fn = control_step = plant_fn = model_params = ctrl_params = unbound
# (the table above)


@jit
def position_error(pd, tip):
    """Task error (m,) of a position task: desired minus actual tip position [m]."""
    return pd - tip


@jit
def pose_error(pd, tip):
    """Task error (6,) of the pose task: position error [m], then the orientation error log3(R_d R^T) [rad].

    ``pd`` and ``tip`` hold the position and the rotation vector of the tip
    orientation relative to its start, psi = log3(R R0^T) (world frame; see
    :func:`flexbase.dynamics.pinocchio.pinocchio_terms`).
    """
    e = pd - tip
    e[3:] = log3(mm(exp3(pd[3:]), exp3(tip[3:]).T))
    return e


def task_error_of(m: int):
    """The task error function of a task of dimension ``m``: :func:`pose_error` for 6, else :func:`position_error`."""
    return pose_error if m == 6 else position_error


@jit(inline="always")
def _rest_torque(H_bm, ab, dq, nle, D_m):
    """Eq. (19) at ddq = 0: ``H_bm^T ab + D_m dq + c_m`` (n,) [N m], with ``nle`` (nv,) = [c_b; c_m]."""
    k, n = H_bm.shape
    tau = np.empty(n)
    for i in range(n):
        s = nle[k + i] + D_m[i] * dq[i]
        for c in range(k):
            s += H_bm[c, i] * ab[c]
        tau[i] = s
    return tau


@jit(inline="always")
def _saturated(tau, tau_max):
    """``tau`` [N m] clipped to +-``tau_max`` (NaN stays NaN)."""
    return np.copysign(tau_max, tau) if abs(tau) > tau_max else tau


def _control_step(t, x, z, ab_meas, vb_noise, cfg, model_p, ctrl_p, ref_p):
    """The sampled control law at time ``t`` [s] and state ``x``: a :class:`~flexbase.structs.ControlStep`.

    Bound by :func:`make_control_step`: ``terms_fn``, ``resolve``,
    ``task_error``, ``ref_fn``.  Reads the model terms, the reference
    (eq. 17's a_ref), resolves the redundancy (``ddq = L w + r``), takes the
    base acceleration (model-predicted: the algebraic loop with the base row
    of eq. (1) solved exactly; or ``ab_meas`` when ``cfg.measured``), and
    applies the inverse dynamics of eq. (19), saturated at ``cfg.tau_max``.
    ``vb_noise`` (k,) is added to the base velocity the controller reads.
    """
    k = cfg.k
    terms = terms_fn(x, model_p)
    pd, vd, ad, z_next = ref_fn(t, z, terms, k, ref_p)
    M, Jt, nle = terms.M, terms.Jt, terms.nle
    nv = M.shape[0]
    n = nv - k
    m = Jt.shape[0]
    v = x[nv:]
    vb = v[:k] + vb_noise
    dq = v[k:]
    H_bm = np.ascontiguousarray(M[:k, k:])
    H_m = np.ascontiguousarray(M[k:, k:])
    J = np.ascontiguousarray(Jt[:, k:])
    # w = a_ref - J'v, with eq. (17)'s a_ref = a_d + K_v (v_d - Jt v) + K_p e
    w = task_error(pd, terms.tip)
    for r in range(m):
        s = vd[r]
        for j in range(nv):
            s -= Jt[r, j] * v[j]
        w[r] = ad[r] + cfg.kv[r] * s + cfg.kp[r] * w[r] - terms.Jtdv[r]
    # what a QP's inequality constraints read, with ab' the last measured base acceleration:
    # w' = w - J_b ab' and tau_0 = H_bm^T ab' + D_m dq + c_m (eq. (19) at ddq = 0)
    w0 = w.copy()
    for r in range(m):
        for c in range(k):
            w0[r] -= Jt[r, c] * ab_meas[c]
    tau_0 = _rest_torque(H_bm, ab_meas, dq, nle, cfg.D_m)
    out = resolve(ControlInput(J, H_bm, H_m, x[:k], x[k:nv], vb, dq, w0, tau_0, cfg.tau_max, cfg.q_min, cfg.q_max,
                               cfg.dq_max), ctrl_p)
    # ddq = A - B ab with A = L w + r and B = L J_b (J_b = Jt's base columns)
    L = out.L
    A = out.r.copy()
    B = np.zeros((n, k))
    for i in range(n):
        for j in range(m):
            A[i] += L[i, j] * w[j]
            for c in range(k):
                B[i, c] += L[i, j] * Jt[j, c]
    if cfg.measured:
        ab = ab_meas
    else:  # the base row of eq. (1): (H_b - H_bm B) ab = -c_b - D_b vb - K_b xi - H_bm A
        S = np.empty((k, k))
        rhs = np.empty(k)
        for a in range(k):
            s = -nle[a]
            for j in range(k):
                s -= cfg.D_b[a, j] * vb[j] + cfg.K_b[a, j] * x[j]
            for j in range(n):
                s -= H_bm[a, j] * A[j]
            rhs[a] = s
            for c in range(k):
                s = M[a, c]
                for j in range(n):
                    s -= H_bm[a, j] * B[j, c]
                S[a, c] = s
        ab = mv(inv_small(S), rhs)
    for i in range(n):  # A becomes ddq
        for c in range(k):
            A[i] -= B[i, c] * ab[c]
    # eq. (19): tau = H_m ddq + H_bm^T ab + D_m dq + c_m, saturated
    tau = _rest_torque(H_bm, ab, dq, nle, cfg.D_m)
    for i in range(n):
        s = tau[i]
        for j in range(n):
            s += H_m[i, j] * A[j]
        tau[i] = _saturated(s, cfg.tau_max[i])
    return ControlStep(tau, pd, out, terms, z_next)


def _torque_step(t, x, z, ab_meas, vb_noise, cfg, model_p, ctrl_p, ref_p):
    """The sampled control law of a torque-kind controller: its ``torque`` at time ``t`` [s] and state ``x``.

    Bound by :func:`make_torque_step`: ``terms_fn``, ``torque``, ``ref_fn``.
    Same signature and result as :func:`_control_step`: the controller reads
    the state with ``vb_noise`` (k,) added to the base velocity, the model
    terms, the reference and the last measured base acceleration
    (:class:`~flexbase.structs.TorqueInput`); its torques are saturated at
    ``cfg.tau_max``; det J_vs is logged, b_b is 0.
    """
    k = cfg.k
    terms = terms_fn(x, model_p)
    pd, vd, ad, z_next = ref_fn(t, z, terms, k, ref_p)
    nv = terms.M.shape[0]
    n = nv - k
    measured = x.copy()
    for c in range(k):
        measured[nv + c] += vb_noise[c]
    out = torque(TorqueInput(t, measured, ab_meas, terms, pd, vd, ad, cfg.tau_max), ctrl_p)
    tau = np.empty(n)
    for i in range(n):
        tau[i] = _saturated(out.tau[i], cfg.tau_max[i])
    det = det_jvs(np.ascontiguousarray(terms.Jt[:, k:]), np.ascontiguousarray(terms.M[:k, k:]))
    return ControlStep(tau, pd, ControlOutput(np.zeros((n, terms.Jt.shape[0])), np.zeros(n), det, 0.0, out.vs_on),
                       terms, z_next)


@jit(inline="always")
def _outside(x, k, cfg):
    """Whether state ``x`` has a joint outside its position limits or above its speed limit (``cfg``)."""
    n = cfg.q_min.shape[0]
    for j in range(n):
        q, dq = x[k + j], x[2 * k + n + j]
        if not cfg.q_min[j] <= q <= cfg.q_max[j] or abs(dq) > cfg.dq_max[j]:
            return True
    return False


def _loop(i0, i1, state, cfg, model_p, plant_p, ctrl_p, ref_p, log):
    """Control samples i0 <= i < i1 from ``state``, logging every ``cfg.log_stride``-th one (row i // log_stride).

    Bound by :func:`make_loop`: ``control_step``, ``plant_fn``.  Returns
    (rows done, status, state), status 0 ok, 1 non-finite state, 2 joint
    speed above ``cfg.qd_max``, 3 non-finite torque from the controller, 4 a
    joint outside its limits at the last sample done (``cfg.stop_at_limit``;
    the state returned is that sample's); after a plant step the state is the one it reached.
    """
    k = cfg.k
    x, ab_meas, z = state
    nv = x.shape[0] // 2
    last = cfg.samples - 1
    for i in range(i0, i1):
        noise = cfg.noise[i if cfg.noise.shape[0] > 1 else 0]  # one row: no noise
        step = control_step(i * cfg.dt, x, z, ab_meas, noise[k:], cfg, model_p, ctrl_p, ref_p)
        if not all_finite(step.tau):
            return i, 3, LoopState(x, ab_meas, z)
        stop = cfg.stop_at_limit and _outside(x, k, cfg)
        x_stop = x.copy() if stop else x  # before the plant step, which may overwrite x
        logged = i % cfg.log_stride == 0  # every log_stride-th sample
        row = i // cfg.log_stride
        if logged:  # before the plant step: x may be the plant's own array, which the step overwrites
            log.t[row] = i * cfg.dt
            log.xi[row] = x[:k]
            log.q[row] = x[k:nv]
            log.vb[row] = x[nv : nv + k]
            log.dq[row] = x[nv + k :]
            log.tau[row] = step.tau
            log.tip[row] = step.terms.tip
            log.tip_des[row] = step.tip_des
            log.det_jvs[row] = step.out.det_jvs
            log.b_b[row] = step.out.b_b
            log.vs_active[row] = 1.0 if step.out.vs_on else 0.0
            log.arm_com[row] = step.terms.com
        x_next, acc = plant_fn(x, step.tau, cfg.dt, plant_p)
        if logged:
            log.ab[row] = acc[:k]
            Jc, Jcdv = step.terms.Jc, step.terms.Jcdv
            for r in range(Jcdv.shape[0]):
                s = Jcdv[r]
                for j in range(nv):
                    s += Jc[r, j] * acc[j]
                log.arm_com_acc[row, r] = s
        ab_meas = acc[:k] + noise[:k]
        if stop:
            return i + 1, 4, LoopState(x_stop, ab_meas, z)
        if i == last:
            return i + 1, 0, LoopState(x_next, ab_meas, z)
        if not all_finite(x_next):
            return i + 1, 1, LoopState(x_next, ab_meas, z)
        if max_abs(x_next[nv + k :]) > cfg.qd_max:
            return i + 1, 2, LoopState(x_next, ab_meas, z)
        x = x_next
        z = step.z_next
    return i1, 0, LoopState(x, ab_meas, z)


def make_control_step(terms_fn, resolve, task_error, ref_fn, compiled: bool):
    """The sampled control law (:func:`_control_step`) around one model, controller, task error and reference.

    ``task_error(p_des, tip) -> (m,)`` is :func:`position_error` or
    :func:`pose_error` (see :func:`task_error_of`); ``ref_fn`` a reference of
    :mod:`flexbase.controllers.trajectory`.  ``compiled`` makes it machine
    code (numba, cached on disk per combination); otherwise Python.
    """
    return specialize(_control_step, compiled, terms_fn=terms_fn, resolve=resolve, task_error=task_error, ref_fn=ref_fn)


def make_torque_step(terms_fn, torque, ref_fn, compiled: bool):
    """The sampled control law of a torque-kind controller (:func:`_torque_step`), compiled or Python."""
    return specialize(_torque_step, compiled, terms_fn=terms_fn, torque=torque, ref_fn=ref_fn)


def make_loop(control_step, plant_fn, compiled: bool):
    """The closed loop (:func:`_loop`) over a control step and a plant step, compiled or Python."""
    return specialize(_loop, compiled, control_step=control_step, plant_fn=plant_fn)


def _call(t, xi, q, vb, dq, ab, z, cfg, model_p, ctrl_p, ref_p):
    """One control step at the measured state; the reference state ``z`` (2,) advances in place.

    The named structures come in as plain tuples (numba types plain tuples
    of arrays in its fast C path, named tuples in Python: tens of
    microseconds per call) and are named again here; the model's scratch
    arrays are made here (cheaper than unboxing them from Python).  Bound: ``control_step``, ``model_params``
    (:attr:`flexbase.dynamics.Model.with_work`, or :func:`_only`), ``ctrl_params`` (the named tuple class of the
    controller's parameters).
    """
    k = xi.shape[0]
    n = q.shape[0]
    x = np.empty(2 * (k + n))
    for i in range(k):
        x[i] = xi[i]
        x[k + n + i] = vb[i]
    for i in range(n):
        x[k + i] = q[i]
        x[2 * k + n + i] = dq[i]
    step = control_step(t, x, z, ab, np.zeros(k), LoopConfig(*cfg), model_params(model_p),
                        ctrl_params(*ctrl_p), ref_p)
    z[0] = step.z_next[0]
    z[1] = step.z_next[1]
    return step.tau


def _only(params):
    """The one argument (the Python path's model parameters)."""
    return params




def make_call(control_step, model_params, ctrl_params, compiled: bool):
    """The controller object's call (:func:`_call`) around one control step, compiled or Python."""
    return specialize(_call, compiled, control_step=control_step, model_params=model_params, ctrl_params=ctrl_params)
