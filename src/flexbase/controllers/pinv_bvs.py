"""``pinv-bvs``: pseudoinverse tip tracking + a bounded vibration-suppression term that is never switched off.

The paper's term b_b n_b G_b vb (eq. 18) meets H_bm ddq_n = G_b vb exactly
inside the null space of J, at a cost that grows as 1/det J_vs; ``pinv-vs``
therefore switches it off near det J_vs = 0.  Here the null-space
acceleration is the damped least-squares solution of the same constraint.
With U (n, n-m) an orthonormal basis of the null space of J and
H_n = H_bm U (k, n-m) the base force per unit self-motion acceleration,

    ddq = J^+ v'_e + U beta,
    beta = argmin |H_n beta - G_b vb|^2 + lambda^2 |beta - beta_0|^2
         = (H_n^T H_n + lambda^2 I)^-1 (H_n^T G_b vb + lambda^2 beta_0),

with lambda = RHO |H_bm|_F (RHO dimensionless: the coupling |H_n| / |H_bm|,
a cosine, below which the self-motion is too weakly coupled to the base to
be used at full gain).  Where |H_n| >> lambda this is the paper's term
(beta -> H_n^-1 G_b vb); at the algorithmic singularity (H_n -> 0, det J_vs
-> 0) it goes continuously to beta_0, so the joint acceleration stays
bounded, |beta - beta_0| <= |G_b vb - H_n beta_0| / (2 lambda).  Here beta_0 = 0;
``pinv-bvs-sd`` puts self-motion damping there.  The tip term J^+ v'_e is
untouched (J U = 0), so tip tracking is the pseudoinverse's everywhere.
"""

import numpy as np
from numba import njit

from ..dynamics.linalg import extended_jacobian, mv, right_pinv
from .nullspace import self_motion_coupling

NAME = "pinv-bvs"
DESCRIPTION = "Pseudoinverse tip tracking + damped least-squares vibration suppression, never switched off (beyond the paper)"

#: lambda / |H_bm|_F of the damped least squares (dimensionless); chosen by the rule in README "Beyond the paper".
RHO = 0.2


@njit(cache=True)
def bounded_vs(J, H_bm, vb, dq, params, rho, k_s):
    """Damped least-squares vibration suppression in the null space of J, with self-motion damping prior.

    The ``resolve`` of ``pinv-bvs`` (k_s = 0) and ``pinv-bvs-sd`` (k_s = K_S),
    with the damping ``rho`` and the rate ``k_s`` as arguments.

    Parameters
    ----------
    J : ndarray, shape (m, n)
        Arm part of the tip Jacobian.
    H_bm : ndarray, shape (k, n)
        Inertia coupling [kg m or kg m^2].
    vb : ndarray, shape (k,)
        Base velocity [m/s or rad/s].
    dq : ndarray, shape (n,)
        Joint velocities [rad/s].
    params : tuple
        ``(G_b (k, k) [kg/s], threshold)`` of :func:`flexbase.controllers.controller_params`
        (the threshold is unused: this term is never switched off).
    rho : float
        Damping of the least squares relative to |H_bm|_F (dimensionless, > 0).
    k_s : float
        Self-motion damping rate [1/s]: beta_0 = -k_s U^T dq (0: none).

    Returns
    -------
    L : ndarray, shape (n, m)
        J^+.
    r : ndarray, shape (n,)
        U beta [rad/s^2].
    det : float
        det J_vs.
    b_b : float
        The paper's scalar that gives the same fraction of the constraint
        (s / det J_vs, s = tr(H_n (H_n^T H_n + lambda^2)^-1 H_n^T) / k in [0, 1]); 0 at det = 0.
    vs_on : bool
        Always True.
    """
    G_b, _ = params
    m, n = J.shape
    k = H_bm.shape[0]
    _, det, _ = extended_jacobian(J, H_bm)
    U, Hn, _ = self_motion_coupling(J, H_bm)
    lam2 = rho * rho * np.sum(H_bm * H_bm)
    A = Hn.T @ Hn + lam2 * np.eye(n - m)
    beta0 = -k_s * (U.T @ dq)
    beta = np.linalg.solve(A, Hn.T @ mv(G_b, vb) + lam2 * beta0)
    share = np.trace(Hn @ np.linalg.solve(A, Hn.T)) / k
    b_b = share / det if det != 0.0 else 0.0
    return right_pinv(J), U @ beta, det, b_b, True


@njit(cache=True)
def resolve(J, H_bm, H_m, vb, dq, params):
    return bounded_vs(J, H_bm, vb, dq, params, RHO, 0.0)
