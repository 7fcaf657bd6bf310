"""The protocol that every controller follows.

A controller resolves the arm's redundancy: at each sample it returns the
joint acceleration it wants as an affine function of the demanded task
acceleration ``w = v'_e`` (eq. 6: the tip acceleration minus the
velocity-product and base-motion parts),

    ddq = L w + r,

with a compiled function

    resolve(J, H_bm, H_m, vb, dq, params) -> (L, r, det_jvs, b_b, vs_on)

J (m, n)       arm part of the tip Jacobian, inertial frame
H_bm (k, n)    inertia coupling matrix
H_m (n, n)     arm inertia matrix
vb (k,)        base velocity [m/s or rad/s]
dq (n,)        joint velocities [rad/s]
params         the tuple from :func:`controller_params`
L (n, m)       the task map; r (n,) the redundancy (e.g. vibration-suppression) term
det_jvs        det J_vs, J_vs = [J; H_bm] (kg m^3 for paper-3r)
b_b            the vibration-suppression scalar actually applied, 1/(kg m^3)
vs_on          whether the vibration-suppression term is on

Because ``w`` contains the base acceleration (``w = a_ref - J'v - J_b ab``),
the affine form lets the simulator solve the algebraic loop between the
controller and the base row of eq. (1) exactly (SPEC section 3), and every
controller ends in the same inverse dynamics, eq. (19):
``tau = H_m ddq + H_bm^T ab + D_m dq + c_m``.

Each controller is one module in this package with ``NAME``,
``DESCRIPTION`` and ``resolve``.
"""

import numpy as np


def controller_params(G_b: np.ndarray, b_b_threshold: float) -> tuple:
    """The parameter tuple passed to every ``resolve``.

    Parameters
    ----------
    G_b : ndarray, shape (k, k)
        Vibration-suppression gain [kg/s].
    b_b_threshold : float
        Vibration suppression is off while ``|b_b| = 1/|det J_vs|`` exceeds it [1/(kg m^3)].
    """
    return (np.ascontiguousarray(G_b, dtype=float), float(b_b_threshold))
