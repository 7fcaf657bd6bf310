"""The gain rule: every vibration-suppression gain from the model at the start, for one stated target.

No per-robot tuning: the rule reads the model the controller believes in at
the initial state (the base block H_b of M(q0, xi0), K_b and D_b) and a
target added damping ratio ``ZETA`` of every base mode.  The page
``docs/gain-rule.md`` states it with its derivation.

**Base modes (arm held rigid).**  With the joints held (ddq = 0) the
linearised base row of eq. (1) is H_b ab + D_b vb + K_b xi = 0.  The
generalised eigenproblem K_b phi = omega^2 H_b phi, with the modes
mass-normalised (Phi^T H_b Phi = I, Phi^T K_b Phi = diag(omega^2)), gives
the frequencies omega_i [rad/s], the modal masses (1 by the normalisation;
:attr:`BaseModes.modal_mass` reports phi_i^T H_b phi_i of the unit-norm
mode shapes) and the passive damping ratios
zeta0_i = phi_i^T D_b phi_i / (2 omega_i) (off-diagonal modal damping neglected).

**G_b.**  The vibration-suppression constraint H_bm ddq = G_b vb (eq. 5) turns
the base row into H_b ab + (D_b + G_b) vb + K_b xi = 0.  Asking for the
added modal damping 2 zeta omega_i in every mode, Phi^T G_b Phi = diag(2 zeta omega_i):

    G_b = H_b Phi diag(2 zeta omega_i) Phi^T H_b          [kg/s, k x k, symmetric positive definite]

(one mode: G_b = 2 zeta sqrt(K_b H_b) = 2 zeta omega m; paper-3r with zeta = 0.3 gives 36.7 kg/s,
the paper's 30 kg/s is zeta = 0.245).

**Gains of the new controllers** (the gains they declare with ``rule=True``,
:class:`flexbase.controllers.base.Gain`, take these values, :func:`rule_gains`):

* ``k_s`` [1/s], the self-motion damping rate: zeta * omega_1 (omega_1 the
  lowest base mode), so that the self-motion momentum that vibration
  suppression stores in the arm decays on the time scale on which the base
  mode is damped, and no faster (faster would undo the suppression);
* ``rho`` [-] of the damped least squares (lambda = rho |H_bm|_F) is
  dimensionless and model-free: :data:`RHO`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import FlexbaseError

#: Target added damping ratio of every base mode [-].
ZETA = 0.3
#: Damped least-squares ratio lambda / |H_bm|_F of the null-space laws [-].
RHO = 0.2


class BaseModes(NamedTuple):
    """The base's modes with the arm held rigid, at the start.

    Attributes
    ----------
    omega : ndarray, shape (k,)
        Undamped natural frequencies, ascending [rad/s].
    zeta0 : ndarray, shape (k,)
        Passive damping ratios from D_b [-].
    Phi : ndarray, shape (k, k)
        Mass-normalised mode shapes (columns; Phi^T H_b Phi = I).
    H_b : ndarray, shape (k, k)
        The base inertia at the start [kg, kg m, kg m^2].
    modal_mass : ndarray, shape (k,)
        phi_i^T H_b phi_i of the unit-norm mode shapes [kg or kg m^2, mixed].
    """

    omega: np.ndarray
    zeta0: np.ndarray
    Phi: np.ndarray
    H_b: np.ndarray
    modal_mass: np.ndarray


def base_modes(H_b: np.ndarray, K_b: np.ndarray, D_b: np.ndarray) -> BaseModes:
    """The modes of H_b ab + D_b vb + K_b xi = 0 (the base with the arm held rigid).

    Parameters
    ----------
    H_b, K_b, D_b : ndarray, shape (k, k)
        Base inertia, stiffness and damping at the start (SI).
    """
    H_b = 0.5 * (np.asarray(H_b, dtype=float) + np.asarray(H_b, dtype=float).T)
    K_b = np.asarray(K_b, dtype=float)
    try:  # K phi = w^2 H_b phi through H_b = L L^T: the symmetric problem L^-1 K L^-T y = w^2 y, phi = L^-T y
        L_inv = np.linalg.inv(np.linalg.cholesky(H_b))
        w2, Y = np.linalg.eigh(L_inv @ (0.5 * (K_b + K_b.T)) @ L_inv.T)
        Phi = L_inv.T @ Y
    except np.linalg.LinAlgError:
        raise FlexbaseError(
            "robot.base: the base inertia at the start is not positive definite; the gain rule needs it"
        ) from None
    if np.any(w2 <= 0):
        raise FlexbaseError("robot.base: stiffness must be positive definite for the gain rule")
    omega = np.sqrt(w2)
    zeta0 = np.einsum("ji,jk,ki->i", Phi, np.asarray(D_b, dtype=float), Phi) / (2.0 * omega)
    unit = Phi / np.linalg.norm(Phi, axis=0)
    modal_mass = np.einsum("ji,jk,ki->i", unit, H_b, unit)
    return BaseModes(omega, zeta0, Phi, H_b, modal_mass)


def modes_at_start(model, x0: np.ndarray, K_b: np.ndarray, D_b: np.ndarray, k: int) -> BaseModes:
    """:func:`base_modes` of ``model`` (a :class:`flexbase.dynamics.Model`) at the state ``x0`` (2 nv,)."""
    M = np.asarray(model.terms(np.ascontiguousarray(x0, dtype=float), model.params).M)
    return base_modes(M[:k, :k], K_b, D_b)


def g_b(modes: BaseModes, zeta: float = ZETA) -> np.ndarray:
    """The vibration-suppression gain G_b (k, k) [kg/s] that adds damping ratio ``zeta`` to every base mode."""
    HP = modes.H_b @ modes.Phi
    return HP @ np.diag(2.0 * zeta * modes.omega) @ HP.T


#: The controllers' own gains that the rule sets (:func:`rule_gains`).
RULE_GAINS = ("k_s", "rho")


def rule_gains(modes: BaseModes, zeta: float = ZETA) -> dict[str, float]:
    """The values of the controllers' own gains that the rule sets (name -> value, SI; the names :data:`RULE_GAINS`)."""
    return {"k_s": float(zeta * modes.omega[0]), "rho": RHO}
