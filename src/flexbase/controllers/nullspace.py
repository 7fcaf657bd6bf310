"""The arm's self-motion and its coupling to the base, shared by ``pinv-bvs`` and the coupling-warped timing."""

import numpy as np

from .._jit import jit


@jit
def null_basis(J):
    """An orthonormal basis of the null space of J (m, n), full row rank: U (n, n - m), J U = 0 (the self-motion)."""
    return np.ascontiguousarray(np.linalg.svd(J)[2][J.shape[0]:].T)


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
    U = null_basis(J)
    H_n = H_bm @ U
    kappa = np.linalg.svd(H_n)[1].min() / np.sqrt(np.sum(H_bm * H_bm))
    return U, H_n, kappa


@jit
def coupled_directions(J, H_bm, cutoff):
    """The vibration-suppression map of the base directions the self-motion can act on: the scale-free switch.

    The constraint of eq. (5), H_bm ddq_n = y inside the null space of J (ddq_n = U beta), is written with
    H_bm's rows normalised, D^-1 H_bm U beta = D^-1 y (D = diag of H_bm's row norms: the units of each base
    direction, kg m or kg m^2, drop out), and solved by the pseudoinverse truncated at ``cutoff``: the directions
    of the singular value decomposition D^-1 H_bm U = W diag(s) V^T with s_i >= cutoff are met exactly, the
    others (the self-motion barely moves the base there: s_i is the cosine of the angle between those base
    forces and what any unit self-motion produces) are left alone.  Every s_i <= 1, so the cutoff is a
    dimensionless share, the same for any robot.  Where every s_i >= cutoff and k = n - m this is the paper's
    term exactly, S y = J_vs^-1 [0; y]; at an algorithmic singularity (det J_vs = 0) some s_i = 0 and that
    direction is dropped instead of the whole term.

    Parameters
    ----------
    J : ndarray, shape (m, n)
        Arm part of the tip Jacobian (full row rank).
    H_bm : ndarray, shape (k, n)
        Inertia coupling [kg m or kg m^2].
    cutoff : float
        The smallest normalised coupling a direction is kept at (dimensionless, in (0, 1)).

    Returns
    -------
    S : ndarray, shape (n, k)
        ddq_n = S y for a demanded base force y (k,) [N or N m] -> [rad/s^2].
    kept : int
        How many of the k directions are met.
    """
    m, n = J.shape
    k = H_bm.shape[0]
    U = null_basis(J)
    d = np.empty(k)
    for i in range(k):
        d[i] = np.sqrt(np.sum(H_bm[i] * H_bm[i]))
        if d[i] == 0.0:  # a base direction no joint couples to: its row stays zero, its s_i = 0
            d[i] = 1.0
    Hn = np.empty((k, n - m))
    for i in range(k):
        for j in range(n - m):
            s = 0.0
            for c in range(n):
                s += H_bm[i, c] * U[c, j]
            Hn[i, j] = s / d[i]
    W, sv, Vt = np.linalg.svd(Hn)
    UV = U @ Vt.T  # (n, n - m): the self-motion along each right singular vector
    S = np.zeros((n, k))
    kept = 0
    for r in range(sv.shape[0]):
        if sv[r] >= cutoff:
            kept += 1
            for a in range(n):
                for b in range(k):
                    S[a, b] += UV[a, r] * W[b, r] / (sv[r] * d[b])
    return S, kept
