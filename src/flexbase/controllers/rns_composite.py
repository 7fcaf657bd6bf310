"""``rns-composite``: reaction null-space composite control with base-velocity damping, tip first, bounded.

D. N. Nenchev, K. Yoshida, P. Vichitkulsawat, M. Uchiyama, "Reaction
null-space control of flexible structure mounted manipulator systems",
IEEE Trans. Robotics and Automation 15(6):1011-1023, 1999 (the paper's
ref. [17]).  Their composite control has two parts: the task motion is
*reactionless* (it lies in the reaction null space, H_bm ddq_task = 0, so
it does not excite the base), and a damping part feeds the base velocity
back through the inertia coupling, H_bm ddq_vs = G_b vb, so the base row of
eq. (2) becomes H_b ab + (D_b + G_b) vb + K_b xi = 0.  Together

    H_bm ddq = G_b vb                                       (N1)

The verbatim form, eq. (3) with the tip inside the reaction null space, is
``rns`` (the reaction has priority, the tip is lost at det J_vs = 0).  Here
the tip has priority and (N1) is met in the damped least-squares sense
inside the null space of J, so the law is bounded everywhere.  With U
(n, n-m) an orthonormal basis of the null space of J, H_n = H_bm U and
lambda = rho |H_bm|_F:

    ddq = J^+ w + U beta,
    beta = argmin |H_n beta - (G_b vb - H_bm J^+ w)|^2 + lambda^2 |beta - beta_0|^2,
    beta_0 = -k_s U^T dq,

i.e. ``ddq = L w + r`` with

    A = H_n^T H_n + lambda^2 I,
    L = (I - U A^-1 H_n^T H_bm) J^+,
    r = U A^-1 (H_n^T G_b vb + lambda^2 beta_0).

J ddq = w exactly (J U = 0).  As lambda -> 0 with H_n of full row rank
(k <= n - m) the residual of (N1) vanishes: the tip motion is reactionless
and the base is damped as asked; for k = n - m this is then eq. (7)'s
extended-Jacobian solution, singular at det J_vs = 0, where here beta goes
continuously to beta_0 instead.  Unlike ``pinv-bvs`` (which only asks
H_bm U beta = G_b vb and lets the tip's own reaction H_bm J^+ w excite the
base), the reaction of the tip motion is cancelled too.  beta_0 damps the
self-motion that absorbs the base's momentum (rate k_s).  Gains: G_b, k_s
and rho from the gain rule (:mod:`flexbase.controllers.gain_rule`).
"""

import numpy as np

from .._jit import jit
from ..dynamics.linalg import extended_jacobian, mv, right_pinv
from ..structs import ControlOutput
from .base import ControlLaw, gain_index
from .nullspace import self_motion_coupling
from .pinv_bvs_sd import GAINS_FROM_RULE

#: rho [-] (lambda = rho |H_bm|_F) and k_s [1/s] of pinv-bvs-sd, from the gain rule.
GAINS = GAINS_FROM_RULE
RHO, K_S = gain_index(GAINS, "rho"), gain_index(GAINS, "k_s")


@jit
def resolve(inp, p):
    J, H_bm = inp.J, inp.H_bm
    m, n = J.shape
    k = H_bm.shape[0]
    rho, k_s = p.gains[RHO], p.gains[K_S]
    _, det, _ = extended_jacobian(J, H_bm)
    U, Hn, _ = self_motion_coupling(J, H_bm)
    lam2 = rho * rho * np.sum(H_bm * H_bm)
    A = Hn.T @ Hn + lam2 * np.eye(n - m)
    Jp = right_pinv(J)
    AH = np.linalg.solve(A, Hn.T)  # (n-m, k)
    L = Jp - U @ (AH @ (H_bm @ Jp))
    beta = AH @ mv(p.G_b, inp.vb) - lam2 * k_s * np.linalg.solve(A, U.T @ inp.dq)
    share = np.trace(Hn @ AH) / k
    b_b = share / det if det != 0.0 else 0.0
    return ControlOutput(L, U @ beta, det, b_b, True)


CONTROLLER = ControlLaw(
    name="rns-composite",
    description="Reaction null-space composite control (Nenchev et al. 1999): reactionless tip motion + base-velocity "
                "damping, tip first, damped least squares; gains from the gain rule",
    resolve=resolve,
    gains=GAINS,
    tracks_exactly=True,  # J U = 0
    respects_limits=False,
)
