"""The arm's self-motion and its coupling to the base, shared by ``pinv-bvs`` and the coupling-warped timing."""

import numpy as np

from .._jit import jit


@jit
def self_motion_coupling(J, H_bm):
    """An orthonormal basis of the self-motion and the base force it produces.

    Parameters
    ----------
    J : ndarray, shape (m, n)
        Arm part of the tip Jacobian (full row rank).
    H_bm : ndarray, shape (k, n)
        Inertia coupling [kg m or kg m^2].

    Returns
    -------
    U : ndarray, shape (n, n - m)
        Orthonormal basis of the null space of J (J U = 0).
    H_n : ndarray, shape (k, n - m)
        H_bm U: base force per unit self-motion acceleration.
    kappa : float
        Coupling index: smallest singular value of H_n over ``|H_bm|_F``, in [0, 1]
        (dimensionless; 0 exactly at an algorithmic singularity, det J_vs = 0, for k = n - m).
    """
    m = J.shape[0]
    U = np.ascontiguousarray(np.linalg.svd(J)[2][m:].T)
    H_n = H_bm @ U
    kappa = np.linalg.svd(H_n)[1].min() / np.sqrt(np.sum(H_bm * H_bm))
    return U, H_n, kappa
