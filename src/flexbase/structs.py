"""The named data that crosses the closed loop's boundaries.

Every structure here is a :class:`typing.NamedTuple` of arrays and numbers,
so that numba compiles it (attribute access by name in nopython mode) and a
field's meaning is read where it is used, never as ``terms[4]``.  The arrays
inside are mutable: a compiled function may fill a preallocated field in
place (the loop log, a reference's state).

Sizes: k base directions, n arm joints, nv = k + n, m task dimension.
State layout everywhere: ``x = [xi (k), q (n), vb (k), dq (n)]``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Terms(NamedTuple):
    """The model's terms at one state (what the controllers and the logger read).

    Attributes
    ----------
    M : ndarray, shape (nv, nv)
        Mass matrix [[H_b, H_bm], [H_bm^T, H_m]] [kg, kg m, kg m^2].
    nle : ndarray, shape (nv,)
        Bias forces [c_b; c_m] (Coriolis, centrifugal and gravity) [N, N m].
    Jt : ndarray, shape (m, nv)
        Tip Jacobian, inertial frame (for the pose task the last three rows are angular).
    Jtdv : ndarray, shape (m,)
        Tip velocity-product acceleration J' v [m/s^2, rad/s^2].
    tip : ndarray, shape (m,)
        Tip position [m] (pose task: then the rotation vector of the tip
        orientation relative to its start, world frame [rad]).
    com : ndarray, shape (3,)
        Centre of mass of the arm links, inertial frame [m].
    Jc : ndarray, shape (3, nv)
        Its Jacobian.
    Jcdv : ndarray, shape (3,)
        Its velocity-product acceleration [m/s^2].
    """

    M: np.ndarray
    nle: np.ndarray
    Jt: np.ndarray
    Jtdv: np.ndarray
    tip: np.ndarray
    com: np.ndarray
    Jc: np.ndarray
    Jcdv: np.ndarray


class ControlInput(NamedTuple):
    """What a controller's ``resolve`` reads at one sample.

    Attributes
    ----------
    J : ndarray, shape (m, n)
        Arm part of the tip Jacobian, inertial frame.
    H_bm : ndarray, shape (k, n)
        Inertia coupling matrix [kg m or kg m^2].
    H_m : ndarray, shape (n, n)
        Arm inertia matrix [kg m^2].
    xi : ndarray, shape (k,)
        Base deflection [m or rad].
    q : ndarray, shape (n,)
        Joint angles [rad].
    vb : ndarray, shape (k,)
        Base velocity (as measured) [m/s or rad/s].
    dq : ndarray, shape (n,)
        Joint velocities [rad/s].
    w : ndarray, shape (m,)
        The task acceleration estimated with the last sample's measured base
        acceleration ab', w = a_ref - J' v - J_b ab' [m/s^2 (, rad/s^2)]
        (the loop solves for the exact one after ``resolve``).
    tau_0 : ndarray, shape (n,)
        The torque of eq. (19) at ddq = 0 with that estimate, H_bm^T ab' + D_m dq + c_m [N m],
        so that tau = H_m ddq + tau_0.
    tau_max : ndarray, shape (n,)
        Joint torque limit [N m] (inf: none).
    q_min, q_max : ndarray, shape (n,)
        Joint position limits [rad] (-inf, inf: none).
    dq_max : ndarray, shape (n,)
        Joint speed limits [rad/s] (inf: none).
    """

    J: np.ndarray
    H_bm: np.ndarray
    H_m: np.ndarray
    xi: np.ndarray
    q: np.ndarray
    vb: np.ndarray
    dq: np.ndarray
    w: np.ndarray
    tau_0: np.ndarray
    tau_max: np.ndarray
    q_min: np.ndarray
    q_max: np.ndarray
    dq_max: np.ndarray


class ControlOutput(NamedTuple):
    """A controller's resolution of the redundancy: ``ddq = L w + r``.

    Attributes
    ----------
    L : ndarray, shape (n, m)
        The task map.
    r : ndarray, shape (n,)
        The redundancy (e.g. vibration-suppression) term [rad/s^2].
    det_jvs : float
        det J_vs, J_vs = [J; H_bm] (kg m^3 for paper-3r).
    b_b : float
        The vibration-suppression scalar applied [1/(kg m^3)].
    vs_on : bool
        Whether the vibration-suppression term is on.
    """

    L: np.ndarray
    r: np.ndarray
    det_jvs: float
    b_b: float
    vs_on: bool


class TorqueInput(NamedTuple):
    """What a torque-kind controller's ``torque`` reads at one sample (:mod:`flexbase.controllers.base`).

    Attributes
    ----------
    t : float
        Time [s].
    x : ndarray, shape (2 nv,)
        The measured state [xi, q, vb, dq] (the base velocity with its sensor noise).
    ab : ndarray, shape (k,)
        The last sample's measured base acceleration [m/s^2 or rad/s^2].
    terms : Terms
        The model terms at the state.
    p_des, v_des, a_des : ndarray, shape (m,)
        The reference at ``t``: desired tip position, velocity, acceleration [m, m/s, m/s^2 (, rad ...)].
    tau_max : ndarray, shape (n,)
        Joint torque limit [N m] (inf: none); the loop saturates the torques at it.
    """

    t: float
    x: np.ndarray
    ab: np.ndarray
    terms: Terms
    p_des: np.ndarray
    v_des: np.ndarray
    a_des: np.ndarray
    tau_max: np.ndarray


class TorqueOutput(NamedTuple):
    """A torque-kind controller's output at one sample.

    Attributes
    ----------
    tau : ndarray, shape (n,)
        Joint torques [N m] (before the loop's saturation).
    vs_on : bool
        Whether its vibration suppression acts (the log's ``vs_active``).
    """

    tau: np.ndarray
    vs_on: bool


class ControlParams(NamedTuple):
    """The parameters every ``resolve`` receives.

    Attributes
    ----------
    G_b : ndarray, shape (k, k)
        Vibration-suppression gain [kg/s].
    threshold : float
        The paper's rule: vibration suppression is off while ``|b_b| = 1/|det J_vs|`` exceeds it
        [1/(kg m^3) for paper-3r]; inf: never.
    cutoff : float
        The scale-free rule: vibration suppression acts in the base directions whose normalised coupling to
        the self-motion is at least this (dimensionless, in [0, 1); 0: every direction).
    gains : ndarray, shape (g,)
        The controller's own gains, in the order of its declaration's ``gains``
        (:class:`flexbase.controllers.base.ControlLaw`: names, units and defaults;
        read them by :func:`~flexbase.controllers.base.gain_index`; a scenario's
        ``[gains]`` table sets them by name).
    """

    G_b: np.ndarray
    threshold: float
    cutoff: float
    gains: np.ndarray


class LoopConfig(NamedTuple):
    """The fixed settings of one closed-loop run (built once by :func:`flexbase.loop.simulate.loop_config`).

    Attributes
    ----------
    dt : float
        Control step [s] (zero-order hold on the torque).
    k : int
        Base directions.
    kp, kv : ndarray, shape (m,)
        Tip feedback gains [s^-2], [s^-1] (eq. 17).
    K_b, D_b : ndarray, shape (k, k)
        Base stiffness and damping the controller believes in.
    D_m : ndarray, shape (n,)
        Arm joint damping [N m s/rad].
    tau_max : ndarray, shape (n,)
        Joint torque saturation [N m] (inf: none).
    q_min, q_max : ndarray, shape (n,)
        Joint position limits [rad] (-inf, inf: none; :class:`flexbase.loop.limits.RunLimits`).
    dq_max : ndarray, shape (n,)
        Joint speed limits [rad/s] (inf: none).
    stop_at_limit : bool
        End the run at the first sample outside the position or speed limits (status 4).
    qd_max : float
        Divergence bound on ``|dq|`` [rad/s].
    measured : bool
        Use the measured base acceleration (else the model-predicted one).
    noise : ndarray, shape (N, 2 k) or (1, 2 k)
        Per sample: base-acceleration noise, then base-velocity noise (seeded draws); one row: the same
        every sample (zeros: no noise).
    samples : int
        Control samples of the run, N.
    log_stride : int
        Every ``log_stride``-th sample is logged (``[simulation] log_rate``).
    """

    dt: float
    k: int
    kp: np.ndarray
    kv: np.ndarray
    K_b: np.ndarray
    D_b: np.ndarray
    D_m: np.ndarray
    tau_max: np.ndarray
    q_min: np.ndarray
    q_max: np.ndarray
    dq_max: np.ndarray
    stop_at_limit: bool
    qd_max: float
    measured: bool
    noise: np.ndarray
    samples: int
    log_stride: int


class LoopState(NamedTuple):
    """What carries from one control sample to the next.

    Attributes
    ----------
    x : ndarray, shape (2 nv,)
        Plant state [xi, q, vb, dq].
    ab_meas : ndarray, shape (k,)
        The last measured base acceleration [m/s^2 or rad/s^2].
    z : ndarray, shape (2,)
        The reference's state (virtual time [s] and its rate; see :mod:`flexbase.controllers.trajectory`).
    """

    x: np.ndarray
    ab_meas: np.ndarray
    z: np.ndarray


class ControlStep(NamedTuple):
    """One evaluation of the sampled control law.

    Attributes
    ----------
    tau : ndarray, shape (n,)
        Joint torques to hold over the step, after saturation [N m].
    tip_des : ndarray, shape (m,)
        Desired tip [m (, rad)].
    out : ControlOutput
        The controller's resolution (det J_vs, b_b, vs_on, ...).
    terms : Terms
        The model terms the law used.
    z_next : ndarray, shape (2,)
        The reference's state at the next sample.
    """

    tau: np.ndarray
    tip_des: np.ndarray
    out: ControlOutput
    terms: Terms
    z_next: np.ndarray
