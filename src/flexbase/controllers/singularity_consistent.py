"""``singularity-consistent``: ddq = b_m n_m + b_b n_b, eqs. (8)-(14), ref. [18].

The null space of the column-augmented Jacobian (eq. 9) gives the two
vector fields n_m = adj(J_vs)[:, :m] v'_e (reactionless motion along the
path: J n_m = det(J_vs) v'_e, H_bm n_m = 0) and n_b = adj(J_vs)[:, m:] G_b vb
(vibration suppression: J n_b = 0, H_bm n_b = det(J_vs) G_b vb).  Both are
polynomial in the configuration, hence bounded everywhere, singular or not.

Choosing b_m = b_b = 1/det J_vs (eqs. 13, 14) gives back eq. (7).  Here both
scalars are the damped reciprocal

    b = det / (det^2 + eps^2),   |b| <= 1 / (2 eps),

with eps = 1 / b_b_threshold where a scenario gives it, i.e. the same
neighbourhood of the singularity that ``pinv-vs`` switches in by the paper's
rule; otherwise the scale-free eps = vs_cutoff vol(J) prod_i |H_bm,i| (vol(J) =
sqrt(det J J^T), |H_bm,i| the row norms).  Since det J_vs = vol(J) prod_i
|H_bm,i| prod_i s_i, with s_i the normalised couplings of
:func:`flexbase.controllers.nullspace.coupled_directions`, |det J_vs| = eps where
prod_i s_i = vs_cutoff: for k = 1, where ``pinv-vs``'s default rule switches.
Away from it (|det| >> eps) b = (1/det)(1 - O(eps^2/det^2)), so the controller agrees with ``extended-jacobian``; at the
singularity b passes through 0 continuously: tip acceleration along the path
and vibration suppression are given up there, and stability is kept (the
Singularity-Consistent trade).

For k != n - m, adj(J_vs) and det J_vs are the generalised ones of
:func:`flexbase.dynamics.linalg.extended_jacobian` (det X and vol(J_vs) >= 0, X the
least-squares solution map), so that b adj -> X away from a rank loss and
-> 0 at one, as in the square case.
"""

import numpy as np

from .._jit import jit
from ..dynamics.linalg import det_small, extended_jacobian, mm, mv
from ..structs import ControlOutput
from .base import ControlLaw


@jit
def resolve(inp, p):
    m = inp.J.shape[0]
    _, det, adj = extended_jacobian(inp.J, inp.H_bm)
    if p.threshold < np.inf:
        eps = 1.0 / p.threshold
    else:
        eps = p.cutoff * np.sqrt(max(det_small(mm(inp.J, inp.J.T)), 0.0))
        for i in range(inp.H_bm.shape[0]):
            eps *= np.sqrt(np.sum(inp.H_bm[i] * inp.H_bm[i]))
    b = det / (det * det + eps * eps)
    return ControlOutput(b * adj[:, :m], b * mv(adj[:, m:], mv(p.G_b, inp.vb)), det, b, True)


CONTROLLER = ControlLaw(
    name="singularity-consistent",
    description="b_m n_m + b_b n_b from the column-augmented Jacobian (eqs. 8-14), b = det/(det^2+eps^2) bounded",
    resolve=resolve,
    tracks_exactly=False,  # J ddq = s w, s = det^2 / (det^2 + eps^2) < 1: the tip gives way near det J_vs = 0
    respects_limits=False,
)
