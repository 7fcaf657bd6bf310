"""The base's vibration energy, about the static equilibrium of the arm's current configuration, and gravity's terms.

SPEC section 9's vibration energy is 1/2 v_b^T H_b v_b + 1/2 dxi^T K_b dxi with dxi = xi - xi_eq, xi_eq the
base's static equilibrium at the start.  Under gravity that equilibrium moves with the arm: a tilting mount
(xarm7-mount's rx, ry; panda-mount's ry) settles at another tilt when the arm's centre of mass has moved, so
measured from the start's equilibrium a base at rest in its new equilibrium still holds "vibration energy", and
a solver minimising it bends the arm's motion to keep the tilt where it was instead of damping the vibration.
Here the potential part is measured from the equilibrium of the current configuration:

    E(x) = 1/2 v_b^T H_b(q) v_b + 1/2 f^T K_e^-1 f,   f = K_b xi + g_b(xi, q),

f the static imbalance of the base (spring force plus the base rows g_b of the generalized gravity; zero at an
equilibrium) and K_e = K_b + dg_b/dxi the effective stiffness at the start's equilibrium (the spring and the
gravity's, symmetric positive definite where the start is a stable equilibrium).  About any equilibrium near
the start's, 1/2 f^T K_e^-1 f is the elastic and gravitational potential energy stored to second order,
1/2 dxi'^T K_e dxi' with dxi' the distance from it.  Without gravity f = K_b xi and K_e = K_b: SPEC's energy
exactly; with a load that does not depend on the configuration (a translating mount: g_b constant) f =
K_b (xi - xi_eq): SPEC's exactly again.

The same module gives the arm rows g_m of the generalized gravity, about which ``optimal``'s torque cost is
taken (:mod:`flexbase.optimal.problem`): the torque that holds the arm up is not effort the cost should trade
vibration for.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .._jit import jit
from ..dynamics.pinocchio import PinocchioModel


@jit
def energy(vb, H_b, f, Ke_inv):
    """E = 1/2 vb^T H_b vb + 1/2 f^T Ke_inv f [J] (module docstring); ``vb``, ``f`` (k,), ``H_b``, ``Ke_inv`` (k, k)."""
    k = vb.shape[0]
    c = 0.0
    for a in range(k):
        for b in range(k):
            c += 0.5 * (vb[a] * H_b[a, b] * vb[b] + f[a] * Ke_inv[a, b] * f[b])
    return c


@jit
def add_energy_derivatives(w, vb, H_b, grad_kinetic, f, Jf, Ke_inv, Lx, Lxx):
    """Add ``w`` times the gradient and the Gauss-Newton Hessian of :func:`energy` to ``Lx`` (2 nv,), ``Lxx``.

    ``grad_kinetic`` (nv,): the configuration gradient of 1/2 vb^T H_b vb; ``Jf`` (k, nv): df/d(xi, q).
    Gradient: (grad_kinetic + Jf^T Ke_inv f) in the configuration, H_b vb in the base velocity; Hessian:
    Jf^T Ke_inv Jf and H_b (the curvature of H_b and of g_b in q left out: DDP needs it positive semi-definite,
    not exact).
    """
    k, nv = Jf.shape
    s = Ke_inv @ f
    S = Ke_inv @ Jf
    for i in range(nv):
        acc = grad_kinetic[i]
        for a in range(k):
            acc += Jf[a, i] * s[a]
        Lx[i] += w * acc
        for j in range(nv):
            acc = 0.0
            for a in range(k):
                acc += Jf[a, i] * S[a, j]
            Lxx[i, j] += w * acc
    for a in range(k):
        acc = 0.0
        for b in range(k):
            acc += H_b[a, b] * vb[b]
            Lxx[nv + a, nv + b] += w * H_b[a, b]
        Lx[nv + a] += w * acc


class VibrationEnergy:
    """The vibration energy E(x) of the module docstring, its derivatives, and the generalized gravity.

    Parameters
    ----------
    pm : PinocchioModel
        The robot's model (gravity as the robot has it).
    xi_eq : ndarray, shape (k,)
        The base's static equilibrium at the start [m or rad].
    q0 : ndarray, shape (n,)
        The arm's joints at the start [rad or m] (K_e is taken at (xi_eq, q0)).

    The kinetic part's configuration gradient is 1/2 a^T d(M a)/dq with a = [v_b; 0], the configuration derivative
    of RNEA at zero velocity and acceleration a without gravity (zero when every base joint is prismatic: each body
    then moves with the base alike, and H_b is constant).
    """

    def __init__(self, pm: PinocchioModel, xi_eq: np.ndarray, q0: np.ndarray):
        self.pm, self.k, self.nv = pm, pm.k, pm.model.nv
        self.K_b = pm.K_b
        self.data = pm.model.createData()
        self.inertial = pin.Model(pm.model)  # the same bodies without gravity: H_b and its gradient
        self.inertial.gravity.linear = np.zeros(3)
        self.inertial_data = self.inertial.createData()
        self.has_gravity = bool(np.any(pm.model.gravity.linear != 0))
        # base joints that all translate move every body alike: H_b is then constant (its gradient zero)
        constant = all("Prismatic" in pm.model.joints[j].shortname() for j in range(1, pm.k + 1))
        self.H_b = None
        self.H_b = self.inertia(np.zeros(2 * self.nv)) if constant else None
        K_e = self.K_b.copy()
        if self.has_gravity:
            dg = pin.computeGeneralizedGravityDerivatives(pm.model, self.data, np.concatenate([xi_eq, q0]))
            K_e = K_e + 0.5 * (dg[: self.k, : self.k] + dg[: self.k, : self.k].T)
            # an unstable start (initial.xi given off a stable one): the spring's
            if np.any(np.linalg.eigvalsh(K_e) <= 0):
                K_e = self.K_b.copy()
        self.K_e = K_e
        self.Ke_inv = np.linalg.inv(K_e)

    def inertia(self, x: np.ndarray) -> np.ndarray:
        """H_b (k, k) at ``x`` (2 nv,)."""
        return self.inertia_gradient(x, False)[0]

    def inertia_gradient(self, x: np.ndarray, gradient: bool) -> tuple[np.ndarray, np.ndarray]:
        """H_b (k, k) at ``x`` and, with ``gradient``, the configuration gradient (nv,) of 1/2 v_b^T H_b v_b."""
        k, nv = self.k, self.nv
        grad_q = np.zeros(nv)
        if self.H_b is not None:
            return self.H_b, grad_q
        if gradient:
            a = np.zeros(nv)
            a[:k] = x[nv : nv + k]
            dtau_dq, _, M = pin.computeRNEADerivatives(self.inertial, self.inertial_data, x[:nv], np.zeros(nv), a)
            grad_q = 0.5 * a @ dtau_dq
        else:
            M = pin.crba(self.inertial, self.inertial_data, x[:nv])
        M = M[:k, :k]
        return np.triu(M) + np.triu(M, 1).T, grad_q  # crba fills the upper triangle

    def gravity(self, x: np.ndarray, derivatives: bool = False):
        """The generalized gravity g (nv,) [N, N m] at ``x`` (2 nv,), and with ``derivatives`` dg/d(xi, q) (nv, nv)."""
        nv = self.nv
        if not self.has_gravity:
            return (np.zeros(nv), np.zeros((nv, nv))) if derivatives else np.zeros(nv)
        g = pin.computeGeneralizedGravity(self.pm.model, self.data, x[:nv]).copy()
        if not derivatives:
            return g
        return g, pin.computeGeneralizedGravityDerivatives(self.pm.model, self.data, x[:nv]).copy()

    def imbalance(self, x: np.ndarray, g: np.ndarray) -> np.ndarray:
        """f = K_b xi + g_b (k,) [N or N m] at ``x`` with the generalized gravity ``g`` there."""
        return self.K_b @ x[: self.k] + g[: self.k]

    def value(self, x: np.ndarray) -> float:
        """E at state ``x`` (2 nv,) [J]."""
        k, nv = self.k, self.nv
        return energy(x[nv : nv + k].copy(), self.inertia(x), self.imbalance(x, self.gravity(x)), self.Ke_inv)

    def values(self, x: np.ndarray) -> np.ndarray:
        """E (N,) [J] at the states ``x`` (N, 2 nv)."""
        return np.array([self.value(row) for row in np.asarray(x, dtype=float)])

    def derivatives(self, x: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """E, its gradient (2 nv,) and its Gauss-Newton Hessian (2 nv, 2 nv) at ``x``
        (:func:`add_energy_derivatives`)."""
        k, nv = self.k, self.nv
        H_b, grad_q = self.inertia_gradient(x, True)
        g, dg = self.gravity(x, True)
        grad, hess = np.zeros(2 * nv), np.zeros((2 * nv, 2 * nv))
        add_energy_derivatives(1.0, x[nv : nv + k].copy(), H_b, grad_q, self.imbalance(x, g), self.jacobian(dg),
                               self.Ke_inv, grad, hess)
        return self.value(x), grad, hess

    def jacobian(self, dg: np.ndarray) -> np.ndarray:
        """df/d(xi, q) (k, nv) from the gravity's derivatives ``dg`` (nv, nv)."""
        Jf = dg[: self.k].copy()
        Jf[:, : self.k] += self.K_b
        return Jf
