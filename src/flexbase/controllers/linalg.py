"""Small dense linear algebra, compiled, shared by the controllers."""

import numpy as np
from numba import njit


@njit(cache=True)
def right_pinv(J):
    """Moore-Penrose pseudoinverse J^T (J J^T)^-1 of a full-row-rank J (m, n) -> (n, m)."""
    return J.T @ np.linalg.inv(J @ J.T)


@njit(cache=True)
def adjugate(A):
    """Adjugate (transposed cofactor matrix) of a square A (n, n), exact also where A is singular.

    ``A @ adjugate(A) = det(A) I`` for every A, so ``adjugate(A) / det(A)`` is
    the inverse where it exists.
    """
    n = A.shape[0]
    adj = np.empty((n, n))
    if n == 1:
        adj[0, 0] = 1.0
        return adj
    minor = np.empty((n - 1, n - 1))
    for i in range(n):
        for j in range(n):
            r = 0
            for a in range(n):
                if a == i:
                    continue
                c = 0
                for b in range(n):
                    if b == j:
                        continue
                    minor[r, c] = A[a, b]
                    c += 1
                r += 1
            sign = 1.0 if (i + j) % 2 == 0 else -1.0
            adj[j, i] = sign * np.linalg.det(minor)
    return adj


@njit(cache=True)
def extended_jacobian(J, H_bm):
    """J_vs = [J; H_bm] (n, n), its determinant and its adjugate."""
    J_vs = np.vstack((J, H_bm))
    return J_vs, np.linalg.det(J_vs), adjugate(J_vs)
