"""Small dense linear algebra, compiled, shared by the controllers and the planar dynamics.

The matrices here are 1x1 to 7x7; for up to 3x3 closed forms avoid LAPACK's
per-call overhead, which would otherwise dominate a control step.
"""

import numpy as np

from .._jit import jit


@jit
def det_small(A):
    """Determinant of a square A (n, n); closed form for n <= 3."""
    n = A.shape[0]
    if n == 1:
        return A[0, 0]
    if n == 2:
        return A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    if n == 3:
        return (A[0, 0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1])
                - A[0, 1] * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
                + A[0, 2] * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]))
    return _det_inverse(A, False)[0]


@jit
def _det_inverse(A, with_inverse=True):
    """det A and A^-1 of a square A (n, n) by Gauss-Jordan elimination with partial pivoting.

    The inverse is unset where det A = 0, and not computed (identity) unless ``with_inverse``.
    """
    n = A.shape[0]
    a = A.copy()
    inv = np.eye(n if with_inverse else 1)
    det = 1.0
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(a[r, c]) > abs(a[p, c]):
                p = r
        if a[p, c] == 0.0:
            return 0.0, inv
        if p != c:
            det = -det
            for j in range(n):
                a[c, j], a[p, j] = a[p, j], a[c, j]
                if with_inverse:
                    inv[c, j], inv[p, j] = inv[p, j], inv[c, j]
        piv = a[c, c]
        det *= piv
        for j in range(n):
            a[c, j] /= piv
            if with_inverse:
                inv[c, j] /= piv
        for r in range(0 if with_inverse else c + 1, n):  # the determinant needs only the rows below
            if r != c and a[r, c] != 0.0:
                f = a[r, c]
                for j in range(n):
                    a[r, j] -= f * a[c, j]
                    if with_inverse:
                        inv[r, j] -= f * inv[c, j]
    return det, inv


@jit
def _cofactor_adjugate(A):
    """Adjugate of A (n = 2 or 3) in closed form (its cofactors): exact at any rank."""
    if A.shape[0] == 2:
        return np.array([[A[1, 1], -A[0, 1]], [-A[1, 0], A[0, 0]]])
    adj = np.empty((3, 3))
    for i in range(3):  # adj[j, i] is the cofactor of A[i, j]: cyclic indices keep the signs
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        for j in range(3):
            j1, j2 = (j + 1) % 3, (j + 2) % 3
            adj[j, i] = A[i1, j1] * A[i2, j2] - A[i1, j2] * A[i2, j1]
    return adj


@jit
def det_adjugate(A):
    """det A and the adjugate of a square A (n, n), exact also where A is singular: ``A adj(A) = det(A) I``.

    Up to 3 x 3 from closed-form cofactors.  Larger ones from one LU
    factorisation with full pivoting, ``P A Q = L U`` (|u_nn| the smallest
    pivot), without dividing by the last pivot: with ``U = [[U1, b], [0, u_nn]]``,

        adj(U) = det(U1) [[u_nn U1^-1, -U1^-1 b], [0, 1]],
        adj(A) = det(P) det(Q) Q adj(U) L^-1 P,

    which stays exact through a rank loss of one (where the adjugate has
    rank one) and is zero below that.  O(n^3), against the n^2
    determinants of the cofactors.

    Returns
    -------
    det : float
    adj : ndarray, shape (n, n)
    """
    n = A.shape[0]
    if n == 1:
        return A[0, 0], np.ones((1, 1))
    if n <= 3:
        return det_small(A), _cofactor_adjugate(A)
    a = A.copy()
    rows = np.arange(n)
    cols = np.arange(n)
    sign = 1.0
    adj = np.zeros((n, n))
    for c in range(n - 1):
        pr, pc, big = c, c, 0.0
        for r in range(c, n):
            for s in range(c, n):
                if abs(a[r, s]) > big:
                    pr, pc, big = r, s, abs(a[r, s])
        if big == 0.0:  # rank below n - 1: the adjugate and the determinant vanish
            return 0.0, adj
        if pr != c:
            sign = -sign
            rows[c], rows[pr] = rows[pr], rows[c]
            for j in range(n):
                a[c, j], a[pr, j] = a[pr, j], a[c, j]
        if pc != c:
            sign = -sign
            cols[c], cols[pc] = cols[pc], cols[c]
            for i in range(n):
                a[i, c], a[i, pc] = a[i, pc], a[i, c]
        piv = a[c, c]
        for r in range(c + 1, n):
            f = a[r, c] / piv
            a[r, c] = f  # L below the diagonal
            for j in range(c + 1, n):
                a[r, j] -= f * a[c, j]
    last = n - 1
    det1 = 1.0
    for i in range(last):
        det1 *= a[i, i]
    u_nn = a[last, last]
    # W = det(U1) [[u_nn U1^-1, -U1^-1 b], [0, 1]] by back substitution, column by column
    W = np.zeros((n, n))
    for j in range(n):
        W[j, j] = 1.0
        for i in range(j - 1, -1, -1):
            s = 0.0
            for p in range(i + 1, j + 1):
                s += a[i, p] * W[p, j]
            W[i, j] = -s / a[i, i]
    for j in range(last):
        for i in range(j + 1):
            W[i, j] *= u_nn / a[j, j]
    # adj(U) L^-1: L^-1 is unit lower triangular; apply it from the right, last column first
    for j in range(n - 2, -1, -1):
        for r in range(j + 1, n):
            f = a[r, j]
            for i in range(n):
                W[i, j] -= W[i, r] * f
    scale = sign * det1
    for i in range(n):
        for j in range(n):
            adj[cols[i], rows[j]] = scale * W[i, j]
    return sign * det1 * u_nn, adj


@jit
def adjugate(A):
    """Adjugate (transposed cofactor matrix) of a square A (n, n), exact also where A is singular.

    ``A @ adjugate(A) = det(A) I`` for every A, so ``adjugate(A) / det(A)`` is
    the inverse where it exists (see :func:`det_adjugate`).
    """
    return det_adjugate(A)[1]


@jit
def inv_small(A):
    """Inverse of a square A (n, n); by the adjugate for n <= 3, else by elimination (inf where singular)."""
    if A.shape[0] <= 3:
        det, adj = det_adjugate(A)
        if det == 0.0:
            adj[:] = np.inf
            return adj
        for i in range(adj.shape[0]):
            for j in range(adj.shape[1]):
                adj[i, j] /= det
        return adj
    det, inv = _det_inverse(A)
    if det == 0.0:
        inv[:] = np.inf
    return inv


@jit
def right_pinv(J):
    """Moore-Penrose pseudoinverse J^T (J J^T)^-1 of a full-row-rank J (m, n) -> (n, m)."""
    return mm(J.T, inv_small(mm(J, J.T)))


#: Relative cut-off of the singular values of H_bm P in :func:`extended_jacobian` (the
#: directions of P's zero eigenvalues give singular values of round-off size).
PINV_RCOND = 1e-10


@jit
def det_jvs(J, H_bm):
    """det J_vs as :func:`extended_jacobian` gives it (the volume of J_vs where it is not square), alone: cheaper."""
    m, n = J.shape
    k = H_bm.shape[0]
    J_vs = np.vstack((J, H_bm))
    if m + k == n:
        return det_small(J_vs)
    gram = mm(J_vs, J_vs.T) if m + k < n else mm(J_vs.T, J_vs)
    return np.sqrt(max(det_small(gram), 0.0))


@jit
def extended_jacobian(J, H_bm):
    """J_vs = [J; H_bm] (m + k, n), its determinant and its adjugate, generalised to k != n - m.

    For k = n - m (square J_vs): det J_vs and adj(J_vs), exactly.

    Otherwise the tip constraint J ddq = w is kept exact and the vibration
    constraint H_bm ddq = y is met by least squares inside the null space of
    J: with P = I - J^+ J and Z = P (H_bm P)^+ (n, k),

        X = [J^+ - Z H_bm J^+,  Z]   (n, m + k),  ddq = X [w; y],

    which is J_vs^-1 when J_vs is square and J_vs^+ when it is wide
    (k < n - m).  ``det`` is then the volume of J_vs, the product of its
    min(m + k, n) singular values (|det J_vs| when square; >= 0, zero exactly
    where the least-squares problem loses rank), and ``adj = det X``, which
    stays bounded where det -> 0 like the adjugate does, so that
    ``adj / det`` is the solution map wherever det != 0.

    Returns
    -------
    J_vs : ndarray, shape (m + k, n)
    det : float
    adj : ndarray, shape (n, m + k)
    """
    J_vs = np.vstack((J, H_bm))
    m, n = J.shape
    k = H_bm.shape[0]
    if m + k == n:
        det, adj = det_adjugate(J_vs)
        return J_vs, det, adj
    gram = mm(J_vs, J_vs.T) if m + k < n else mm(J_vs.T, J_vs)
    vol = np.sqrt(max(det_small(gram), 0.0))
    J_pinv = right_pinv(J)
    P = np.eye(n) - mm(J_pinv, J)
    Z = mm(P, np.linalg.pinv(mm(H_bm, P), PINV_RCOND))
    X = np.empty((n, m + k))
    X[:, :m] = J_pinv - mm(Z, mm(H_bm, J_pinv))
    X[:, m:] = Z
    return J_vs, vol, vol * X


@jit(inline="always")
def cholesky_solve_inplace(M, f):
    """Solve M a = f for a symmetric positive definite M (n, n), in place: f (n,) becomes a.

    Reads M's lower triangle and overwrites it with the Cholesky factor L (M = L L^T).
    """
    n = M.shape[0]
    for j in range(n):
        s = M[j, j]
        for p in range(j):
            s -= M[j, p] * M[j, p]
        d = np.sqrt(s)
        M[j, j] = d
        for i in range(j + 1, n):
            s = M[i, j]
            for p in range(j):
                s -= M[i, p] * M[j, p]
            M[i, j] = s / d
    for i in range(n):
        s = f[i]
        for p in range(i):
            s -= M[i, p] * f[p]
        f[i] = s / M[i, i]
    for i in range(n - 1, -1, -1):
        s = f[i]
        for p in range(i + 1, n):
            s -= M[p, i] * f[p]
        f[i] = s / M[i, i]


@jit
def mm(A, B):
    """Matrix product A (p, q) B (q, r) by plain loops: faster than a BLAS call at these sizes."""
    p, q = A.shape
    r = B.shape[1]
    C = np.zeros((p, r))
    for i in range(p):
        for j in range(q):
            a = A[i, j]
            for c in range(r):
                C[i, c] += a * B[j, c]
    return C


@jit
def mv(A, x):
    """Matrix-vector product A (p, q) x (q,) by plain loops."""
    p, q = A.shape
    y = np.zeros(p)
    for i in range(p):
        s = 0.0
        for j in range(q):
            s += A[i, j] * x[j]
        y[i] = s
    return y


@jit
def all_finite(a):
    """Whether every entry of the 1-D array ``a`` is finite (no temporary array, unlike ``np.isfinite``)."""
    for v in a:
        if not np.isfinite(v):
            return False
    return True


@jit
def max_abs(a):
    """The largest absolute value of the 1-D array ``a`` (0 for an empty one)."""
    big = 0.0
    for v in a:
        big = max(big, abs(v))
    return big


#: Below this rotation angle [rad] exp3 and log3 use their Taylor series (the closed forms divide by it).
SMALL_ANGLE = 1e-6


@jit
def exp3(w):
    """Rotation matrix (3, 3) of the rotation vector w (3,) [rad] (Rodrigues' formula).

    ``exp3(w) = I + sin(t)/t [w]x + (1 - cos(t))/t^2 [w]x^2`` with t = |w|.
    """
    t = np.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    if t < SMALL_ANGLE:
        a, b = 1.0 - t * t / 6.0, 0.5 - t * t / 24.0
    else:
        a, b = np.sin(t) / t, (1.0 - np.cos(t)) / (t * t)
    W = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    return np.eye(3) + a * W + b * mm(W, W)


@jit
def log3(R):
    """Rotation vector (3,) [rad] of a rotation matrix R (3, 3), angle in [0, pi]; the inverse of :func:`exp3`.

    Near pi, where ``R - R^T`` vanishes, the axis comes from the symmetric
    part ``(R + R^T)/2 - cos(t) I = (1 - cos(t)) u u^T`` and its sign from
    ``R - R^T``.
    """
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)  # cos(t)
    v = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])  # sin(t) u
    s = np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    t = np.arctan2(s, c)
    if t < SMALL_ANGLE:
        return (1.0 + t * t / 6.0) * v
    if t < np.pi - 1e-3:
        return (t / s) * v
    c = max(-1.0, c)
    S = 0.5 * (R + R.T) - c * np.eye(3)
    i = np.argmax(np.array([S[0, 0], S[1, 1], S[2, 2]]))
    u = S[:, i] / np.sqrt(S[i, i] * (1.0 - c))
    if u[0] * v[0] + u[1] * v[1] + u[2] * v[2] < 0.0:
        u = -u
    return t * u
