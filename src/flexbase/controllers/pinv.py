"""``pinv``: pseudoinverse tip tracking without vibration suppression (eq. 15 with zeta_a = 0).

Any k, n, m: only det_jvs is reported, which for k != n - m is the volume of
J_vs (see :func:`flexbase.dynamics.linalg.extended_jacobian`).
"""

import numpy as np

from .._jit import jit
from ..dynamics.linalg import det_jvs, right_pinv
from ..structs import ControlOutput
from .base import ControlLaw


@jit
def resolve(inp, p):
    det = det_jvs(inp.J, inp.H_bm)
    return ControlOutput(right_pinv(inp.J), np.zeros(inp.J.shape[1]), det, 0.0, False)


CONTROLLER = ControlLaw(
    name="pinv",
    description="Pseudoinverse tip tracking, no vibration suppression (eq. 15, zeta_a = 0)",
    resolve=resolve,
    tracks_exactly=True,
    respects_limits=False,
)
