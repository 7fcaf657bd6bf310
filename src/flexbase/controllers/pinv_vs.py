"""``pinv-vs``: the paper's method, eqs. (16)-(20).

ddq = J^+ v'_e + b_b n~_b G_b vb, with n~_b the last k columns of adj(J_vs)
(so that J n~_b = 0 and H_bm n~_b = det(J_vs) I) and b_b = 1/det J_vs:
the second term meets the vibration-suppression constraint H_bm ddq_n =
G_b vb (eq. 5) inside the null space of J.  Near an algorithmic singularity
|b_b| grows without bound, so the term is switched off near it.  Two rules:

* the paper's (a scenario that gives ``[gains] b_b_threshold``, as the paper's own
  scenarios do): off (b_b = 0) while |b_b| exceeds the threshold.  Its unit is
  that of 1/det J_vs (1/(kg m^3) for paper-3r), different for every robot;
* the scale-free one (the default, ``[gains] vs_cutoff``): the constraint is met
  in every base direction whose normalised coupling to the self-motion is at
  least the cutoff and dropped in the others
  (:func:`flexbase.controllers.nullspace.coupled_directions`).  For k = 1
  (paper-3r) it is the paper's on/off switch with a dimensionless threshold; for
  real arms, whose weakest mount direction the self-motion barely moves
  (couplings of 1e-6 to 1e-4 on the xArm 7 and the Panda), it keeps the term on
  in the directions it can act in.  The logged b_b is then the share of the
  directions met over det J_vs (the paper's 1/det J_vs when all are met), and
  vs_on is true while one is.  Both rules apply when both are given.

For k != n - m (J_vs not square) the same code runs on the generalised
adjugate of :func:`flexbase.dynamics.linalg.extended_jacobian`: the term is the least-
squares solution of the vibration-suppression constraint inside the null
space of J, ddq_n = P (H_bm P)^+ G_b vb with P = I - J^+ J (exact when
k < n - m), b_b = 1 / vol(J_vs) with vol the product of J_vs's singular
values (>= 0, so det_jvs then has no sign changes), and the same switching
test: off while |b_b| exceeds the threshold, i.e. near a rank loss of H_bm P.
"""

import numpy as np

from .._jit import jit
from ..dynamics.linalg import extended_jacobian, mv, right_pinv
from ..structs import ControlOutput
from .base import ControlLaw
from .nullspace import coupled_directions


@jit
def resolve(inp, p):
    m = inp.J.shape[0]
    k = inp.H_bm.shape[0]
    _, det, adj = extended_jacobian(inp.J, inp.H_bm)
    b_b = 1.0 / det if det != 0.0 else np.inf
    on = abs(b_b) <= p.threshold
    if not on:
        b_b = 0.0
    if p.cutoff == 0.0:  # the paper's rule alone: eq. (18) as written
        return ControlOutput(right_pinv(inp.J), b_b * mv(adj[:, m:], mv(p.G_b, inp.vb)), det, b_b, on)
    S, kept = coupled_directions(inp.J, inp.H_bm, p.cutoff)
    if not on:
        kept = 0
    r = mv(S, mv(p.G_b, inp.vb)) if kept else np.zeros(inp.J.shape[1])
    return ControlOutput(right_pinv(inp.J), r, det, kept / k / det if kept else 0.0, kept > 0)


CONTROLLER = ControlLaw(
    name="pinv-vs",
    description="Pseudoinverse tip tracking + switched vibration-suppression null-space term (the paper, eqs. 16-20)",
    resolve=resolve,
    tracks_exactly=True,
    respects_limits=False,
    switches_vs=True,
)
