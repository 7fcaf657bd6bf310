"""``extended-jacobian``: ddq = J_vs^-1 [v'_e; G_b vb], eq. (7).

Exact tip tracking and exact vibration suppression while J_vs is
invertible; both terms grow as 1/det J_vs near an algorithmic singularity,
which is what the paper's method avoids.

For k != n - m, J_vs^-1 becomes the generalised inverse of
:func:`flexbase.dynamics.linalg.extended_jacobian`: the tip constraint exact, the
vibration constraint by least squares inside the null space of J (J_vs^+
when k < n - m), with b_b = 1 / vol(J_vs).
"""

import numpy as np

from .._jit import jit
from ..dynamics.linalg import extended_jacobian, mv
from ..structs import ControlOutput
from .base import ControlLaw


@jit
def resolve(inp, p):
    m = inp.J.shape[0]
    _, det, adj = extended_jacobian(inp.J, inp.H_bm)
    b_b = 1.0 / det if det != 0.0 else np.inf  # exactly singular: a non-finite torque, which ends the run as diverged
    return ControlOutput(b_b * adj[:, :m], b_b * mv(adj[:, m:], mv(p.G_b, inp.vb)), det, b_b, True)


CONTROLLER = ControlLaw(
    name="extended-jacobian",
    description="Square extended Jacobian J_vs = [J; H_bm] inverted (eq. 7); unbounded at algorithmic singularities",
    resolve=resolve,
    tracks_exactly=True,  # while J_vs is invertible
    respects_limits=False,
)
