"""``pinv``: pseudoinverse tip tracking without vibration suppression (eq. 15 with zeta_a = 0).

Any k, n, m: only det_jvs is reported, which for k != n - m is the volume of
J_vs (see :func:`flexbase.dynamics.linalg.extended_jacobian`).
"""

import numpy as np
from numba import njit

from ..dynamics.linalg import extended_jacobian, right_pinv

NAME = "pinv"
DESCRIPTION = "Pseudoinverse tip tracking, no vibration suppression (eq. 15, zeta_a = 0)"


@njit(cache=True)
def resolve(J, H_bm, H_m, vb, dq, params):
    _, det, _ = extended_jacobian(J, H_bm)
    return right_pinv(J), np.zeros(J.shape[1]), det, 0.0, False
