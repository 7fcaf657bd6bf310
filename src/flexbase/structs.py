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


class ControlParams(NamedTuple):
    """The parameters every ``resolve`` receives.

    Attributes
    ----------
    G_b : ndarray, shape (k, k)
        Vibration-suppression gain [kg/s].
    threshold : float
        Vibration suppression is off while ``|b_b|`` exceeds it [1/(kg m^3)].
    gains : ndarray, shape (g,)
        The controller's own gains, in the order of its module's ``GAINS``
        (names and defaults declared there; a scenario's ``[gains]`` table
        sets them by name).
    """

    G_b: np.ndarray
    threshold: float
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


class LoopLog(NamedTuple):
    """The signals logged at every control sample, row i for sample i (time-first).

    Each field becomes a :class:`~flexbase.loop.simulate.SimulationResult`
    attribute of the same name and ``timeseries.csv`` columns.  To log one
    more signal: add a field here with its width in :data:`LOG_WIDTHS`, write
    it in ``_loop`` (:mod:`flexbase.loop.kernels`); its columns
    ``<name>_1..`` follow the SPEC ones.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time of the sample [s].
    xi, vb, ab : ndarray, shape (N, k)
        Base deflection [m or rad], velocity, acceleration.
    q, dq : ndarray, shape (N, n)
        Joint angles [rad] and velocities [rad/s].
    tau : ndarray, shape (N, n)
        Joint torques held over the following step [N m].
    tip, tip_des : ndarray, shape (N, m)
        Actual and desired tip [m (, rad)].
    det_jvs, b_b, vs_active : ndarray, shape (N,)
        det J_vs, the vibration-suppression scalar applied [1/(kg m^3)], 1 while it is on.
    arm_com, arm_com_acc : ndarray, shape (N, 3)
        Centre of mass of the arm links and its acceleration, inertial [m, m/s^2].
    """

    t: np.ndarray
    xi: np.ndarray
    vb: np.ndarray
    ab: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    tip: np.ndarray
    tip_des: np.ndarray
    det_jvs: np.ndarray
    b_b: np.ndarray
    vs_active: np.ndarray
    arm_com: np.ndarray
    arm_com_acc: np.ndarray


#: Width of each logged signal: a size name (k, n, m), a number, or None for a scalar per sample.
LOG_WIDTHS = {"t": None, "xi": "k", "vb": "k", "ab": "k", "q": "n", "dq": "n", "tau": "n", "tip": "m", "tip_des": "m",
              "det_jvs": None, "b_b": None, "vs_active": None, "arm_com": 3, "arm_com_acc": 3}


def allocate_log(N: int, k: int, n: int, m: int) -> LoopLog:
    """A zeroed :class:`LoopLog` of ``N`` rows for the sizes ``k``, ``n``, ``m``."""
    sizes = {"k": k, "n": n, "m": m}
    shape = lambda w: (N,) if w is None else (N, sizes.get(w, w))  # noqa: E731
    return LoopLog(**{name: np.zeros(shape(LOG_WIDTHS[name])) for name in LoopLog._fields})
