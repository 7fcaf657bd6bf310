"""``qp-vs``: vibration suppression as a small QP per control step, with the joint torque limits as constraints.

Which literature.  The per-step QP over the joint accelerations with the
torque bounds of the inverse dynamics as linear inequalities is the one of
QP-based inverse-dynamics / whole-body control: L. Saab, O. E. Ramos,
F. Keith, N. Mansard, P. Soueres, J.-Y. Fourquet, "Dynamic whole-body motion
generation under rigid contacts and other unilateral constraints", IEEE
Trans. Robotics 29(2):346-362, 2013, with the task hierarchy of A. Escande,
N. Mansard, P.-B. Wieber, "Hierarchical quadratic programming: Fast online
humanoid-robot motion generation", Int. J. Robotics Research
33(7):1006-1028, 2014 (here two levels: the tip task exactly, then the
objective).  The objective is the vibration-suppression constraint of the
paper (eq. 5, H_bm ddq_n = G_b vb; the base-velocity damping of Nenchev et
al.'s reaction null-space control, IEEE T-RA 15(6), 1999) in the damped
least-squares form of ``pinv-bvs-sd`` (this project's,
:func:`flexbase.controllers.pinv_bvs.vs_problem`).  It follows none of these
papers exactly: it is ``pinv-bvs-sd`` with joint limits.  Solver: ProxQP
(A. Bambade, S. El-Kazdadi, A. Taylor, J. Carpentier, "PROX-QP: Yet another
quadratic programming solver for robotics and beyond", RSS 2022; the
``proxsuite`` package, dense backend).

The law.  With U (n, n-m) an orthonormal basis of the null space of J,
H_n = H_bm U, lambda = rho |H_bm|_F and beta_0 = -k_s U^T dq:

    ddq = J^+ w + U beta,
    beta = argmin  |H_n beta - G_b vb|^2 + lambda^2 |beta - beta_0|^2
           s.t.    |tau_0 + H_m (J^+ w' + U beta)|_j <= tau_max,j   for every joint j with a finite limit,

with tau = H_m ddq + tau_0 the inverse dynamics of eq. (19) (tau_0 =
H_bm^T ab' + D_m dq + c_m).  Where the limits cannot all hold (the tip task
alone needs more than a limit, or a torque limit and a speed limit below ask
for opposite things), the least violation comes first, the objective second
(the two-level hierarchy of Escande et al.): level 1 finds the smallest
violations s (the least squares of the rows, each divided by its norm |C_j|,
C = H_m U the torque per unit beta, so s is in units of beta), level 2 the
objective's optimum among the beta that violate no row by more than level 1
does (two ProxQP solves, each well posed; where the limits can hold, s = 0
and level 2 is the QP above with hard bounds).  Joints whose torque the
self-motion cannot change (|C_j| ~ 0) are left to the loop's saturation.
J ddq = w exactly (J U = 0): the tip has priority over the limits too (what
the arm cannot deliver the loop's saturation clips, as for every controller).

Why the null space only, and what is estimated.  The loop needs ddq = L w +
r affine in the task acceleration w (which holds the base acceleration:
w = a_ref - J'v - J_b ab, solved with the base row of eq. (1) after
``resolve``; :mod:`flexbase.controllers.base`).  The QP therefore returns
only r = U beta, with L = J^+ fixed, and evaluates its inequality
constraints at the estimates w' and ab' made with the last sample's
measured base acceleration (``inp.w``, ``inp.tau_0``).  beta depends on w
only through the constraints, so: without a torque limit, or wherever the
unconstrained optimum meets the limits (then the QP is not solved: the
unconstrained optimum is the QP's), the law is exactly affine in w and
equal to ``pinv-bvs-sd``; where a limit is active, the torques meet it up to
the one-sample change of the base acceleration, H_m J^+ J_b (ab' - ab) +
H_bm^T (ab - ab'), which the loop's saturation then clips.

Gains: G_b, rho and k_s from the gain rule (:mod:`flexbase.controllers.gain_rule`)
unless the scenario sets them; the limits are the run's (``[limits]``: the URDF's
effort, position and speed limits, ``[simulation] torque_limit`` first for the torques).

Position and velocity limits (SPEC section 8) are rows of the same kind on
the joint accelerations, the velocity damper of Faverjon & Tournassoud
(B. Faverjon, P. Tournassoud, "A local based approach for path planning of
manipulators with a high number of degrees of freedom", ICRA 1987) in the
form of QP-based control (O. Kanoun, F. Lamiraux, P.-B. Wieber, "Kinematic
control of redundant manipulators: generalizing the task-priority framework
to inequality tasks", IEEE Trans. Robotics 27(4):785-792, 2011): the speed
is kept within

    v_lo = max(-dq_max, -k_l (q - q_min)) <= dq <= v_hi = min(dq_max, k_l (q_max - q)),

so a joint comes to a limit no faster than exponentially at the rate k_l
(the gain ``limit_rate``), its speed reaching zero there, and its speed stays
within its limit; the joint accelerations bring the speed to these bounds at
the rate 4 k_l,

    4 k_l (v_lo - dq) <= J^+ w' + U beta <= 4 k_l (v_hi - dq),

which makes the approach to a position limit critically damped (q'' + 4 k_l
q' + 4 k_l^2 (q - q_max) <= 0: no overshoot) and asks a joint faster than its
limit (the tip task can make it one) for a deceleration the torques can give,
not for its whole excess in one step.  These rows (C = U) join the torque
rows in the same two-level QP.
"""

import numpy as np
import proxsuite
from numba import objmode

from .._jit import jit
from ..dynamics.linalg import mv, right_pinv
from ..structs import ControlOutput
from .base import ControlLaw, Gain, gain_index
from .pinv_bvs import vs_problem
from .pinv_bvs_sd import GAINS_FROM_RULE

#: pinv-bvs-sd's gains (rho [-], k_s [1/s]), from the gain rule, and the velocity damper's rate.
GAINS = (*GAINS_FROM_RULE, Gain("limit_rate", "1/s", "the velocity damper's rate k_l at the position limits",
                                 default=10.0))
RHO, K_S, LIMIT_RATE = gain_index(GAINS, "rho"), gain_index(GAINS, "k_s"), gain_index(GAINS, "limit_rate")


def _proxqp(H, g, C, lower, upper, E=None, e=None):
    """ProxQP's solution of min x^T H x / 2 + g^T x s.t. lower <= C x <= upper (and E x = e), or None if it did not
    converge."""
    qp = proxsuite.proxqp.dense.QP(H.shape[0], 0 if E is None else E.shape[0], C.shape[0])
    qp.settings.eps_abs = 1e-9
    qp.settings.eps_rel = 0.0
    qp.init(H, g, E, e, *((C, lower, upper) if C.shape[0] else (None, None, None)))
    qp.solve()
    return qp.results.x if qp.results.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED else None


def solve_limited(A, g, C, lower, upper):
    """The two-level QP of the module docstring with ProxQP: beta (d,), or NaNs if a solver did not converge.

    Parameters
    ----------
    A : ndarray, shape (d, d)
        Hessian of the objective (d = n - m); ``g`` (d,) its linear part: the objective is
        beta^T A beta - 2 g^T beta (+ const).
    C : ndarray, shape (l, d)
        The l limit rows: H_m U for a torque limit [kg m^2], U for a joint acceleration bound.
    lower, upper : ndarray, shape (l,)
        Their bounds on C beta (-inf, inf: none on that side) [N m, rad/s^2].
    """
    d = A.shape[0]
    norm = np.sqrt(np.sum(C * C, axis=1))
    keep = norm > 1e-9 * norm.max(initial=0.0)  # rows that the self-motion can change
    if not keep.any():
        return np.linalg.solve(A, g)
    C, lower, upper = C[keep] / norm[keep, None], lower[keep] / norm[keep], upper[keep] / norm[keep]
    rows = C.shape[0]
    # level 1: the least violations s, min |s|^2 over (beta, s) s.t. C beta - s <= upper, C beta + s >= lower
    H = np.zeros((d + rows, d + rows))
    H[d:, d:] = np.eye(rows)
    inf = np.full(rows, np.inf)
    first = _proxqp(H, np.zeros(d + rows), np.block([[C, -np.eye(rows)], [C, np.eye(rows)]]),
                    np.concatenate([-inf, lower]), np.concatenate([upper, inf]))
    if first is None:
        return np.full(d, np.nan)
    # level 2: the objective among the beta that violate each row no more than level 1's: the rows it violates
    # (by more than the solver's tolerance) held where level 1 left them (a thin band of bounds can look
    # infeasible to ProxQP),
    # the others as bounds widened to level 1's values
    reached = C @ first[:d]
    violated = np.maximum(reached - upper, lower - reached) > 1e-7 * max(1.0, np.abs(reached).max())
    held = ~violated
    beta = _proxqp(2.0 * A, -2.0 * g, C[held], np.minimum(lower, reached)[held], np.maximum(upper, reached)[held],
                   C[violated] if violated.any() else None, reached[violated] if violated.any() else None)
    return np.full(d, np.nan) if beta is None else np.ascontiguousarray(beta)


@jit
def acceleration_bounds(inp, rate):
    """The joint acceleration bounds (n,), (n,) [rad/s^2] of the velocity damper (module docstring) at rate
    ``rate`` [1/s]; -inf, inf for a joint without position or speed limits."""
    n = inp.q.shape[0]
    lo, hi = np.empty(n), np.empty(n)
    for j in range(n):
        q, dq = inp.q[j], inp.dq[j]
        hi[j] = 4.0 * rate * (min(inp.dq_max[j], rate * (inp.q_max[j] - q)) - dq)
        lo[j] = 4.0 * rate * (max(-inp.dq_max[j], -rate * (q - inp.q_min[j])) - dq)
    return lo, hi


@jit
def resolve(inp, p):
    U, A, g, b_b, det = vs_problem(inp, p, p.gains[RHO], p.gains[K_S])
    Jp = right_pinv(inp.J)
    beta = np.linalg.solve(A, g)
    lo, hi = acceleration_bounds(inp, p.gains[LIMIT_RATE])
    lim = np.flatnonzero(np.isfinite(inp.tau_max))
    acc = np.flatnonzero(np.isfinite(lo) | np.isfinite(hi))
    if lim.size or acc.size:
        a_p = mv(Jp, inp.w)  # ddq at beta = 0
        C = np.vstack((np.ascontiguousarray((inp.H_m @ U)[lim]), np.ascontiguousarray(U[acc])))
        at_zero = np.concatenate(((inp.tau_0 + mv(inp.H_m, a_p))[lim], a_p[acc]))  # torques, accelerations
        lower = np.concatenate((-inp.tau_max[lim], lo[acc])) - at_zero
        upper = np.concatenate((inp.tau_max[lim], hi[acc])) - at_zero
        row = mv(C, beta)
        if np.any(row < lower) or np.any(row > upper):  # else the unconstrained optimum is the QP's
            with objmode(beta="float64[::1]"):
                beta = solve_limited(A, g, C, lower, upper)
    return ControlOutput(Jp, U @ beta, det, b_b, True)


CONTROLLER = ControlLaw(
    name="qp-vs",
    description="pinv-bvs-sd as a QP per step (ProxQP) with the joint torque, position and speed limits as "
                "constraints, G_b, rho, k_s from the gain rule (beyond the paper)",
    resolve=resolve,
    gains=GAINS,
    tracks_exactly=True,  # J U = 0: the tip has priority over the limits
    respects_limits=True,  # torque limits, and position and speed limits by the velocity damper (module docstring)
)
