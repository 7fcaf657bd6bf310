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

with lambda = rho |H_bm|_F (rho, the gain `rho`, dimensionless: the coupling |H_n| / |H_bm|,
a cosine, below which the self-motion is too weakly coupled to the base to
be used at full gain).  Where |H_n| >> lambda this is the paper's term
(beta -> H_n^-1 G_b vb); at the algorithmic singularity (H_n -> 0, det J_vs
-> 0) it goes continuously to beta_0, so the joint acceleration stays
bounded, |beta - beta_0| <= |G_b vb - H_n beta_0| / (2 lambda).  Here beta_0 = 0;
``pinv-bvs-sd`` puts self-motion damping there.  The tip term J^+ v'_e is
untouched (J U = 0), so tip tracking is the pseudoinverse's everywhere.
"""

import numpy as np

from .._jit import jit
from ..dynamics.linalg import det_jvs, mv, right_pinv
from ..structs import ControlOutput
from .base import ControlLaw, Gain, gain_index
from .nullspace import self_motion_coupling

#: The controller's own gain and its default (chosen by the rule in README "Beyond the paper").
GAINS = (Gain("rho", "-", "lambda / |H_bm|_F of the damped least squares (> 0)", default=0.2),)
RHO = gain_index(GAINS, "rho")


@jit
def vs_problem(inp, p, rho, k_s):
    """The damped least-squares problem of :func:`bounded_vs` at one sample.

    Parameters
    ----------
    inp : ControlInput
        J, H_bm, vb and dq are read.
    p : ControlParams
        G_b [kg/s] is read.
    rho : float
        Damping of the least squares relative to |H_bm|_F (dimensionless, > 0).
    k_s : float
        Self-motion damping rate [1/s]: beta_0 = -k_s U^T dq (0: none).

    Returns
    -------
    U : ndarray, shape (n, n - m)
        Orthonormal basis of the null space of J.
    A : ndarray, shape (n - m, n - m)
        The normal matrix H_n^T H_n + lambda^2 I (H_n = H_bm U).
    g : ndarray, shape (n - m,)
        Its right-hand side H_n^T G_b vb + lambda^2 beta_0: beta = A^-1 g.
    b_b : float
        The paper's scalar that gives the same fraction of the constraint (s / det J_vs,
        s = tr(H_n A^-1 H_n^T) / k in [0, 1]; 0 at det = 0).
    det : float
        det J_vs.
    """
    J, H_bm = inp.J, inp.H_bm
    m, n = J.shape
    k = H_bm.shape[0]
    det = det_jvs(J, H_bm)
    U, Hn, _ = self_motion_coupling(J, H_bm)
    lam2 = rho * rho * np.sum(H_bm * H_bm)
    A = Hn.T @ Hn + lam2 * np.eye(n - m)
    g = Hn.T @ mv(p.G_b, inp.vb) - lam2 * k_s * (U.T @ inp.dq)
    share = np.trace(Hn @ np.linalg.solve(A, Hn.T)) / k
    return U, A, g, (share / det if det != 0.0 else 0.0), det


@jit
def bounded_vs(inp, p, rho, k_s):
    """Damped least-squares vibration suppression in the null space of J, with self-motion damping prior.

    The ``resolve`` of ``pinv-bvs`` (k_s = 0) and ``pinv-bvs-sd``, with the
    damping ``rho`` and the rate ``k_s`` as arguments (see :func:`vs_problem`).

    Returns
    -------
    ControlOutput
        L = J^+ (n, m); r = U beta (n,) [rad/s^2]; det J_vs; b_b (:func:`vs_problem`); vs_on always True.
    """
    U, A, g, b_b, det = vs_problem(inp, p, rho, k_s)
    return ControlOutput(right_pinv(inp.J), U @ np.linalg.solve(A, g), det, b_b, True)


@jit
def resolve(inp, p):
    return bounded_vs(inp, p, p.gains[RHO], 0.0)


CONTROLLER = ControlLaw(
    name="pinv-bvs",
    description="Pseudoinverse tip tracking + damped least-squares vibration suppression, never switched off "
                "(beyond the paper)",
    resolve=resolve,
    gains=GAINS,
    tracks_exactly=True,  # J U = 0
    respects_limits=False,
)
