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
    """

    J: np.ndarray
    H_bm: np.ndarray
    H_m: np.ndarray
    xi: np.ndarray
    q: np.ndarray
    vb: np.ndarray
    dq: np.ndarray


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
