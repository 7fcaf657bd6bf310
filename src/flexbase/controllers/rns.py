"""``rns``: Reaction Null-Space vibration control, eq. (3), ref. [17].

Vibration suppression has priority: ddq = H_bm^+ G_b vb + P zeta with
P = I - H_bm^+ H_bm the reaction null space.  The tip is tracked inside it:
zeta = (J P)^+ (v'_e - J H_bm^+ G_b vb), so the tip motion is reactionless.
J P loses rank exactly at the algorithmic singularities (det J_vs = 0), where
(J P)^+ is unbounded.

The formulas hold as written for any k, n, m (H_bm^+ is the least-squares
inverse when k > n); det_jvs is then the volume of J_vs
(:func:`flexbase.dynamics.linalg.extended_jacobian`).
"""

import numpy as np

from .._jit import jit
from ..dynamics.linalg import det_jvs
from ..structs import ControlOutput
from .base import ControlLaw


@jit
def resolve(inp, p):
    J, H_bm = inp.J, inp.H_bm
    n = J.shape[1]
    det = det_jvs(J, H_bm)
    H_pinv = np.linalg.pinv(H_bm)
    P = np.eye(n) - H_pinv @ H_bm
    L = P @ np.linalg.pinv(J @ P)
    vs = H_pinv @ (p.G_b @ inp.vb)
    return ControlOutput(L, vs - L @ (J @ vs), det, 0.0, True)


CONTROLLER = ControlLaw(
    name="rns",
    description="Reaction null-space: vibration control H_bm^+ G_b vb first, reactionless tip tracking in its null "
                "space (eq. 3)",
    resolve=resolve,
    tracks_exactly=True,  # while J P has full row rank (away from det J_vs = 0)
    respects_limits=False,
)
