"""The elastic mount identified from a measured log: ``flexbase identify``.

**Forced response** (:func:`identify`).  The base rows of eq. (1),

    H_b(xi, q) ab + H_bm(xi, q) ddq + c_b(xi, q, vb, dq) + D_b vb + K_b xi = 0,

are linear in the entries of K_b and D_b.  With the arm's terms from
Pinocchio (``-rnea(xi, q, vb, dq, ab, ddq)`` over the base rows: masses,
Coriolis terms and gravity of the robot model) as the left-hand side ``y``,
every sample gives k equations ``K_b xi + D_b vb = y``, solved for the
entries of K_b and D_b by linear least squares (full symmetric: one parameter
per upper-triangle entry; ``diagonal``: the k diagonal ones).  The mount's
mass and inertia are those of the robot model unless ``platform`` is asked.

**Platform** (``platform``, a ``[mount]`` robot).  The base rows are linear in
the dynamic parameters of the platform (the body of the last mount joint):
``y = K_b xi + D_b vb + Y_p dpi`` with ``Y_p`` the base rows of Pinocchio's
joint torque regressor (``computeJointTorqueRegressor``) over the platform
body's parameters and ``dpi`` their difference from the model's.  The
parameters are the mount's own (SPEC section 7: centre of mass at the platform
origin): the mass and the six entries of the inertia about the origin
(:data:`PLATFORM_PARAMS`).  Those whose regressor over the base rows is
identically zero (seen at a generic state: a mass the axes do not move, an
inertia about an axis the mount does not turn about) are left out and listed
as not seen; the others are fitted with K_b and D_b and go through the same
noise compensation, standard errors and excitation checks.  The platform's
regressor depends on the base signals (xi, vb, ab), so its noise terms use
its derivatives with respect to them (central differences).  What the
smoothing itself does to the nonlinear terms (the equation of smoothed
signals is not the smoothed equation) is not in the standard errors: it is
O(width^2), hence the smaller default kernel :data:`PLATFORM_WIDTH_S`.  The
platform mass is seen through the arm, the one known mass: a log where the
arm accelerates well (a fast path) determines it best.

Signals.  Every measured column is smoothed by one Gaussian kernel (standard
deviation :data:`WIDTH_S`), and the derivatives (vb, when not logged, and ab
from xi; ddq from q) are the derivatives of the same smoothed signals, so
every term of the equation is smoothed alike; the kernel's half width at each
end of the log is dropped.  Accelerations come from positions (twice
differentiated), not from velocities: a sampled, zero-order-held run has
velocities with a kink at every sample, and differentiating them once leaves a
sampling error (a bias of K_b on fast axes) that positions (smooth to the first
derivative) do not.  For the same reason a logged ``ab`` is read but not
used: samples of an acceleration that jumps at every sample miss its drift
within each step, which biases D_b by about K_b dt / 2.

Standard errors.  Each measured column is taken to carry white noise whose
standard deviation is estimated from the log (what the filter removes from
it: the median of what a short Savitzky-Golay smoothing removes).  That noise is propagated, to first order, through
the filter, the
Pinocchio terms and the least-squares solution: the covariance of the
estimate is ``B (sum_c sigma_c^2 h_c h_c^T) B`` with ``B = (A^T A)^-1`` and
``h_c`` the sensitivity of ``A^T r`` to each sample of column c (r the base-row residual).  This is what
the (strongly coloured, after differentiation) noise really does; a
residual-variance formula for white residuals would not be.  The same noise
model gives the bias that noise on the regressor (xi, vb) causes, by itself (``E[dA^T dA]``)
and correlated with the noise of the left-hand side (``E[dA^T dy]``: ab
from the same xi); the estimate solves the compensated normal equations
``(A^T A - E[dA^T dA]) theta = A^T y - E[dA^T dy]``.  When the fit's
residual is larger than the propagated noise explains (an arm model that does
not match, or signals the filter distorts), the covariance is scaled by the
ratio of the two, and the report says so.

Excitation.  The estimate is refused, naming the parameter combination, when
the log cannot determine it: when the regressor's signal part (``A^T A`` less
its expected noise part ``E[dA^T dA]``, columns scaled to unit norm) is not
positive definite or its condition number (the square root of the Gram's,
reported as ``condition_number``) exceeds :data:`MAX_CONDITION`; when a
combination's standard error exceeds :data:`MAX_RELATIVE_STD` of the
estimates' own scale (the diagonal entries); or when a diagonal entry is not
more than 1 / MAX_RELATIVE_STD standard errors above zero.

**Free decay** (:func:`free_decay`).  The arm held still and the base
released: each ``xi_i`` is fitted (nonlinear least squares) by a decaying
sinusoid ``exp(-sigma t) (a cos(w_d t) + b sin(w_d t)) + c``, giving the
axis' natural frequency ``f = sqrt(w_d^2 + sigma^2) / (2 pi)`` [Hz] and
damping ratio ``zeta = sigma / (2 pi f)``, and with the model's H_b at the
held pose the per-axis ``K_ii = H_b,ii (2 pi f)^2`` and ``D_ii = 2 zeta (2 pi
f) H_b,ii`` (exact for decoupled axes, such as planar translations).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import FlexbaseError
from ..robots.model import PRESETS, Robot

#: Standard deviation of the Gaussian smoothing kernel [s] and where it is cut [kernel widths].
WIDTH_S = 0.01
#: The kernel's default with ``platform`` [s]: the smoothing's own error (module docstring) is O(width^2).
PLATFORM_WIDTH_S = 0.005
KERNEL_CUT = 8.0
#: Savitzky-Golay window [samples] and polynomial order of the noise estimate.
NOISE_WINDOW = 15
POLYORDER = 4
#: A parameter combination whose standard error exceeds this share of the estimates' scale is refused.
MAX_RELATIVE_STD = 1.0 / 3.0
#: Largest condition number of the excitation (the regressor's signal part, unit-norm columns) accepted.
MAX_CONDITION = 1.0e3
#: Measured columns: prefix -> (size attribute of the robot, required).
MEASURED = {"xi": ("k", True), "vb": ("k", False), "ab": ("k", False), "q": ("n", True), "dq": ("n", True),
            "tau": ("n", False)}
#: timeseries.csv columns that a log may carry but identification does not use (computed, not measured).
IGNORED = re.compile(
    r"^(tip_[xyz]|tip_des_[xyz]|tip_r[123]|tip_des_r[123]|tip_err|det_jvs|b_b|vs_active|arm_com_a?[xyz])$"
)
#: The platform's inertial parameters (``--platform``), the mount's model of it (SPEC section 7: its centre of mass at
#: its origin): name -> index in Pinocchio's dynamic parameters of a body, ``[m, mc_x, mc_y, mc_z, I_xx, I_xy, I_yy,
#: I_xz, I_yz, I_zz]`` (inertia about the body origin, in its frame).
PLATFORM_PARAMS = {("platform_mass", 0, 0): 0, ("platform_inertia", 0, 0): 4, ("platform_inertia", 0, 1): 5,
                   ("platform_inertia", 1, 1): 6, ("platform_inertia", 0, 2): 7, ("platform_inertia", 1, 2): 8,
                   ("platform_inertia", 2, 2): 9}
PLATFORM_KINDS = ("platform_mass", "platform_inertia")
#: Largest joint-angle range [rad] over a free-decay log ("the arm held still").
HELD_RANGE_RAD = 1e-3


@dataclass(frozen=True, eq=False)
class MeasuredLog:
    """The measured columns of a log.  Time-first arrays, SI units.

    Attributes
    ----------
    t : (N,) time [s], evenly spaced
    xi : (N, k) base deflection [m or rad]
    q, dq : (N, n) joint angles [rad] and velocities [rad/s]
    vb, ab : (N, k) or None
        Measured base velocity and acceleration, when logged (``ab`` is not used: module docstring).
    tau : (N, n) or None
        Joint torques [N m] (read, not needed by the base rows).
    source : str
        Where the log came from (for messages and the written robot file).
    """

    t: np.ndarray
    xi: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    vb: np.ndarray | None = None
    ab: np.ndarray | None = None
    tau: np.ndarray | None = None
    source: str = "log"

    @property
    def dt(self) -> float:
        """Sample interval [s]."""
        return float(self.t[1] - self.t[0])


def read_log(path, robot: Robot) -> MeasuredLog:
    """Read and check a CSV log (header row; the timeseries.csv names) for ``robot``.

    Raises
    ------
    FlexbaseError
        For a missing or unreadable file, unknown or missing columns, columns
        that do not match the robot's k and n, text or NaN values, and time
        that does not increase evenly.
    """
    import pandas as pd

    path = Path(path)
    try:
        frame = pd.read_csv(path)
    except FileNotFoundError:
        raise FlexbaseError(f"LOG: file not found: {path}") from None
    except (IsADirectoryError, PermissionError) as exc:
        raise FlexbaseError(f"LOG: cannot read {path}: {exc.strerror}; allowed: a readable CSV file") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise FlexbaseError(f"LOG: {path} is not a CSV table: {str(exc).splitlines()[0]}") from None
    return log_from_columns({str(c).strip(): frame[c].to_numpy() for c in frame.columns}, robot, str(path))


def log_from_columns(columns: dict, robot: Robot, source: str = "log") -> MeasuredLog:
    """A :class:`MeasuredLog` from named columns (name -> (N,) array), checked as :func:`read_log` says."""
    groups = {p: {} for p in MEASURED}
    if "t" not in columns:
        raise FlexbaseError(f"LOG: required column 't' is missing in {source}")
    for name in columns:
        m = re.match(r"^(xi|vb|ab|q|dq|tau)_([1-9][0-9]*)$", name)
        if m:
            groups[m.group(1)][int(m.group(2))] = name
        elif name != "t" and not IGNORED.match(name):
            raise FlexbaseError(
                f"LOG: unknown column {name!r}; allowed: t, xi_i, vb_i, ab_i (i = 1..k), q_j, dq_j, tau_j "
                "(j = 1..n) and the other timeseries.csv columns"
            )
    arrays = {}
    for prefix, (size, required) in MEASURED.items():
        want = getattr(robot, size)
        got = sorted(groups[prefix])
        if not got and not required:
            continue
        if got != list(range(1, want + 1)):
            have = ", ".join(groups[prefix][i] for i in got) or "none"
            raise FlexbaseError(f"LOG: columns {prefix}_*: the robot {Path(robot.name).name} has {size} = {want} "
                                f"({prefix}_1..{prefix}_{want}), the log has {have}")
        arrays[prefix] = np.column_stack([_numbers(columns[groups[prefix][i]], groups[prefix][i]) for i in got])
    t = _numbers(columns["t"], "t")
    if t.size < 2:
        raise FlexbaseError(f"LOG: {source} has {t.size} rows; allowed: at least 2")
    step = np.diff(t)
    if np.any(step <= 0):
        i = int(np.argmax(step <= 0)) + 1
        raise FlexbaseError(
            f"t: must increase from row to row; row {i + 1} has t = {t[i]:.9g} s after t = {t[i - 1]:.9g} s"
        )
    if np.max(np.abs(step - step.mean())) > 1e-6 * step.mean():
        raise FlexbaseError(
            f"t: the samples must be evenly spaced (the filter assumes it); steps from {step.min():.6g} "
            f"to {step.max():.6g} s"
        )
    return MeasuredLog(t=t, source=source, **arrays)


def _numbers(values, name: str) -> np.ndarray:
    """A column as finite floats, or a one-line error naming the first bad row (row 1 = first data row)."""
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        bad = next(i for i, v in enumerate(values) if not _is_number(v))
        raise FlexbaseError(f"LOG: column {name}, data row {bad + 1}: {values[bad]!r} is not a number") from None
    if not np.all(np.isfinite(arr)):
        bad = int(np.argmax(~np.isfinite(arr)))
        raise FlexbaseError(
            f"LOG: column {name}, data row {bad + 1}: {arr[bad]} (empty or not finite); allowed: finite numbers"
        )
    return arr


def _is_number(value) -> bool:
    try:
        float(value)
        return True
    except (TypeError, ValueError):
        return False


class _Filter:
    """The signal filter of a log (Gaussian kernel and its exact derivatives, interior rows only) and its noise
    estimate.

    The smoothed signal is ``x~(t) = sum_s kappa(t - t_s) x_s`` with a Gaussian ``kappa`` of standard deviation
    ``width_s`` [s] (normalised to unit sum, cut at +-:data:`KERNEL_CUT` widths); velocities and accelerations are
    the derivatives of that one function (with the cut kernel's moments, so exact on parabolas).  So the linear terms
    of eq. (1) stay balanced however fast the
    base vibrates: every term is smoothed alike.
    """

    def __init__(self, dt: float, rows: int, width_s: float):
        from scipy.signal import savgol_coeffs

        self.h = max(1, math.ceil(KERNEL_CUT * width_s / dt))
        self.w = 2 * self.h + 1
        if rows < 3 * self.w:
            raise FlexbaseError(f"LOG: {rows} rows are too few for the filter window of {self.w} samples "
                                f"({self.w * dt:.4g} s); allowed: at least {3 * self.w} rows")
        tau = (self.h - np.arange(self.w)) * dt  # t - t_s for the samples of a window, oldest first
        kappa = np.exp(-0.5 * (tau / width_s) ** 2)
        kappa /= kappa.sum()
        # the cut kernel's own moments (not the Gaussian's), so that constants, ramps and parabolas come out exactly
        m2, m4 = kappa @ tau**2, kappa @ tau**4
        self.coeffs = [kappa, -tau / m2 * kappa, 2 * (tau**2 - m2) / (m4 - m2**2) * kappa]
        self.gram = np.array([[a @ b for b in self.coeffs] for a in self.coeffs])
        self.noise_coeffs = savgol_coeffs(NOISE_WINDOW, POLYORDER, use="dot")

    def apply(self, x: np.ndarray, deriv: int) -> np.ndarray:
        """Filtered ``x`` (N, c) -> (N - 2h, c): the smoothed value or its ``deriv``-th time derivative."""
        from numpy.lib.stride_tricks import sliding_window_view

        return sliding_window_view(x, self.w, axis=0) @ self.coeffs[deriv]

    def noise_std(self, x: np.ndarray) -> np.ndarray:
        """Standard deviation (c,) of white noise on the columns of ``x``: what a short Savitzky-Golay smoothing
        removes.

        The median absolute value (times 1.4826, exact for Gaussian noise) ignores the few samples
        where the signal itself changes faster than the smoothing follows (a switch of the controller).
        """
        from numpy.lib.stride_tricks import sliding_window_view

        h = NOISE_WINDOW // 2
        removed = x[h:-h] - sliding_window_view(x, NOISE_WINDOW, axis=0) @ self.noise_coeffs
        return 1.4826 * np.median(np.abs(removed), axis=0) / np.sqrt(1.0 - self.noise_coeffs[h])

    def transpose(self, g: np.ndarray, deriv: int, rows: int) -> np.ndarray:
        """``F_d^T g``: g (N - 2h, p) on the interior rows -> (rows, p) on the raw samples."""
        out = np.zeros((rows, g.shape[1]))
        for j, c in enumerate(self.coeffs[deriv]):
            out[j : j + g.shape[0]] += c * g
        return out


def _parameters(k: int, diagonal: bool) -> list[tuple[str, int, int]]:
    pairs = [(i, i) for i in range(k)] if diagonal else [(i, j) for i in range(k) for j in range(i, k)]
    return [(kind, i, j) for kind in ("stiffness", "damping") for i, j in pairs]


def _label(param) -> str:
    kind, i, j = param
    return kind if kind == "platform_mass" else f"{kind}[{i + 1}][{j + 1}]"


def _matrices(theta: np.ndarray, params, k: int) -> tuple[np.ndarray, np.ndarray]:
    out = {"stiffness": np.zeros((k, k)), "damping": np.zeros((k, k))}
    for value, (kind, i, j) in zip(theta, params):
        if kind in out:
            out[kind][i, j] = out[kind][j, i] = value
    return out["stiffness"], out["damping"]


@dataclass
class Identification:
    """K_b and D_b identified from a log, with standard errors.

    Attributes
    ----------
    stiffness, damping : ndarray, shape (k, k)
        K_b [N/m, N m/rad], D_b [N s/m, N m s/rad].
    stiffness_std, damping_std : ndarray, shape (k, k)
        Their standard errors (0 for entries not fitted, with ``diagonal``).
    residual_rms : float
        RMS of the base-row residual of the fit [N or N m].
    condition_number : float
        Of the regressor's signal part, unit-norm columns (module docstring).
    noise_std : dict
        Estimated noise standard deviation of each measured column, SI.
    noise_ratio : float
        Residual variance over the variance the propagated noise explains; the covariance was scaled by it when > 1.
    width_s : float
        Standard deviation of the Gaussian kernel [s]; ``window`` its cut length [samples]; ``dt`` the sample
        interval [s]; ``rows`` the samples fitted.
    platform : dict or None
        With ``--platform``: ``platform_mass`` [kg], ``platform_inertia`` (3 x 3 about the platform origin [kg m^2],
        None where not seen), their ``*_std`` and ``platform_not_seen`` (names); see :func:`_platform_result`.
    """

    stiffness: np.ndarray
    damping: np.ndarray
    stiffness_std: np.ndarray
    damping_std: np.ndarray
    residual_rms: float
    condition_number: float
    noise_std: dict
    noise_ratio: float
    width_s: float
    window: int
    dt: float
    rows: int
    diagonal: bool
    source: str = "log"
    platform: dict | None = None

    def as_json(self) -> dict:
        """The ``--json`` object (SPEC section 7), with the ``platform`` keys when the platform was fitted."""
        return {"stiffness": self.stiffness.tolist(), "damping": self.damping.tolist(),
                "stiffness_std": self.stiffness_std.tolist(), "damping_std": self.damping_std.tolist(),
                "residual_rms": self.residual_rms, "condition_number": self.condition_number, **(self.platform or {})}


def identify(log: MeasuredLog, robot: Robot, diagonal: bool = False, width_s: float | None = None,
             platform: bool = False) -> Identification:
    """Fit K_b and D_b to the base rows of eq. (1) over ``log`` (module docstring).

    Parameters
    ----------
    log : MeasuredLog
    robot : Robot
        The arm's model (its K_b and D_b are not used).
    diagonal : bool
        Fit diagonal K_b and D_b only.
    width_s : float, optional
        Standard deviation of the Gaussian kernel [s] (default :data:`WIDTH_S`, :data:`PLATFORM_WIDTH_S` with
        ``platform``).
    platform : bool
        Also fit the platform's mass and inertia that the base rows see (a ``[mount]`` robot; module docstring).

    Raises
    ------
    FlexbaseError
        When the log does not excite some parameter combination enough to determine it, or ``platform`` is asked of
        a robot without a ``[mount]``.
    """
    import pinocchio as pin

    from ..dynamics.pinocchio import build_pinocchio

    k, N = robot.k, log.t.size
    width_s = (PLATFORM_WIDTH_S if platform else WIDTH_S) if width_s is None else width_s
    if not width_s > 0:
        raise FlexbaseError(f"--width: must be > 0 s, got {width_s}")
    filt = _Filter(log.dt, N, width_s)
    # per measured column: [(derivative order, signal)], signals xi, vb, ab, q, dq, ddq
    raw = {"xi": log.xi, "q": log.q, "dq": log.dq}
    uses = {"xi": [(0, "xi"), (2, "ab")] + ([] if log.vb is not None else [(1, "vb")]), "q": [(0, "q"), (2, "ddq")],
            "dq": [(0, "dq")]}
    if log.vb is not None:
        raw["vb"], uses["vb"] = log.vb, [(0, "vb")]
    sig = {s: filt.apply(raw[c], d) for c, ds in uses.items() for d, s in ds}
    T = N - 2 * filt.h
    pm = build_pinocchio(robot)
    seen = _platform_seen(pm, robot) if platform else {}
    y, Y, dq_, dv_, M_ = _base_terms(pm, sig, k, [10 * (seen.platform_joint - 1) + c for c in seen.values()])
    params = _parameters(k, diagonal) + list(seen)
    p = len(params)
    A = np.zeros((T, k, p))
    for col, (kind, i, j) in enumerate(params):
        if kind in PLATFORM_KINDS:
            A[:, :, col] = Y[:, :, col - p + len(seen)]
            continue
        z = sig["xi"] if kind == "stiffness" else sig["vb"]
        A[:, i, col] += z[:, j]
        if i != j:
            A[:, j, col] += z[:, i]
    A2, y2 = A.reshape(T * k, p), y.reshape(T * k)
    norms = np.linalg.norm(A2, axis=0)
    if np.any(norms == 0):
        raise FlexbaseError(
            f"LOG: not enough excitation: {_label(params[int(np.argmin(norms))])} has an all-zero regressor "
            "(the base does not move in that direction); nothing identified"
        )
    # sensitivities of y = -rnea_b to each filtered signal, (T, k, width)
    dy = {"xi": -dq_[:, :, :k], "q": -dq_[:, :, k:], "vb": -dv_[:, :, :k], "dq": -dv_[:, :, k:], "ab": -M_[:, :, :k],
          "ddq": -M_[:, :, k:]}
    sigma = {c: filt.noise_std(raw[c]) for c in uses}
    # noise on the regressor: its expected Gram E[dA^T dA] and its correlation with the noise of y, E[dA^T dy]
    vb_from = ("vb", 0) if "vb" in uses else ("xi", 1)
    # the regressor's entries that carry noise: (column, row, raw column, its index, derivative, d entry / d signal)
    entries = []
    for col, (kind, i, j) in enumerate(params):
        if kind not in PLATFORM_KINDS:
            c, dz = ("xi", 0) if kind == "stiffness" else vb_from
            entries += [(col, row, c, other, dz, np.ones(T)) for row, other in {(i, j), (j, i)}]
    if seen:
        dY = _regressor_sensitivities(pm, sig, k, [10 * (seen.platform_joint - 1) + c for c in seen.values()])
        for s, (c, dz) in {"xi": ("xi", 0), "vb": vb_from, "ab": ("xi", 2)}.items():
            for pc, row, other in np.ndindex(len(seen), k, k):
                g = dY[s][:, row, pc, other]
                if np.any(g):
                    entries.append((p - len(seen) + pc, row, c, other, dz, g))
    E_AA, E_Ay = np.zeros((p, p)), np.zeros(p)
    for col, row, c, other, dz, g in entries:
        var = sigma[c][other] ** 2
        E_Ay[col] += var * sum(filt.gram[dz, d] * (g @ dy[s][:, row, other]) for d, s in uses[c])
        for col2, row2, c2, l2, dz2, g2 in entries:
            if row2 == row and (c2, l2) == (c, other):
                E_AA[col, col2] += var * filt.gram[dz, dz2] * (g @ g2)
    gram = A2.T @ A2 - E_AA  # what the signal, not the noise, contributes
    scaled = gram / np.outer(norms, norms)
    vals, vecs = np.linalg.eigh(scaled)
    if vals[0] <= 0 or vals[0] < vals[-1] / MAX_CONDITION**2:
        raise FlexbaseError(
            f"LOG: not enough excitation: the log does not move the base along {_combination(vecs[:, 0], params)} "
            f"above the measurement noise (columns scaled to unit norm; condition number "
            f"{math.sqrt(vals[-1] / vals[0]) if vals[0] > 0 else math.inf:.3g}); nothing identified"
        )
    condition = float(math.sqrt(vals[-1] / vals[0]))
    B = np.linalg.inv(gram)
    theta = B @ (A2.T @ y2 - E_Ay)
    K, D = _matrices(theta, params, k)
    estimate = {param: value for param, value in zip(params, theta)}
    if seen:  # the model with the identified platform: the sensitivities below are those of the true equation
        dyn = pm.model.inertias[seen.platform_joint].toDynamicParameters()
        for param, column in seen.items():  # the body also carries the links fixed to the platform
            dyn[column] += estimate[param]
            kind, i, j = param
            estimate[param] += seen.model_mass if kind == "platform_mass" else seen.model_inertia[i, j]
        pm.model.inertias[seen.platform_joint] = pin.Inertia.FromDynamicParameters(dyn)
        _, _, dq_, dv_, M_ = _base_terms(pm, sig, k, [])
        dy = {"xi": -dq_[:, :, :k], "q": -dq_[:, :, k:], "vb": -dv_[:, :, :k], "dq": -dv_[:, :, k:],
              "ab": -M_[:, :, :k], "ddq": -M_[:, :, k:]}
    sens = {**{s: -v for s, v in dy.items()}, "xi": K - dy["xi"], "vb": D - dy["vb"]}  # of r = A theta - y
    resid = y - np.einsum("tip,p->ti", A, theta)
    info = np.zeros((p, p))
    predicted = np.zeros((T, k))
    noise = {}
    for c, ds in uses.items():
        for j in range(raw[c].shape[1]):
            noise[f"{c}_{j + 1}"] = float(sigma[c][j])
            h = sum(filt.transpose(np.einsum("tip,ti->tp", A, sens[s][:, :, j]), d, N) for d, s in ds)
            info += sigma[c][j] ** 2 * h.T @ h
            S = np.stack([sens[s][:, :, j] for _, s in ds], axis=-1)  # (T, k, len(ds))
            G = filt.gram[np.ix_([d for d, _ in ds], [d for d, _ in ds])]
            predicted += sigma[c][j] ** 2 * np.einsum("tia,ab,tib->ti", S, G, S)
    ratio = float(np.sum(resid**2) / max(np.sum(predicted), 1e-300))
    cov = B @ info @ B * max(1.0, ratio)
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    K_std, D_std = _matrices(std, params, k)
    _check_identified(cov, params, estimate, seen.model_inertia if seen else None, condition)
    return Identification(
        stiffness=K,
        damping=D,
        stiffness_std=K_std,
        damping_std=D_std,
        residual_rms=float(np.sqrt(np.mean(resid**2))),
        condition_number=condition,
        noise_std=noise,
        noise_ratio=ratio,
        width_s=width_s,
        window=filt.w,
        dt=log.dt,
        rows=T,
        diagonal=diagonal,
        source=log.source,
        platform=_platform_result(seen, estimate, std, params) if seen else None,
    )


def _combination(u: np.ndarray, params) -> str:
    """A parameter direction as text: its (at most four) largest coefficients, scaled to a largest of 1, with their
    names."""
    u = u / u[np.argmax(np.abs(u))]
    top = sorted(np.argsort(-np.abs(u))[:4])
    text = " ".join(f"{'+' if u[i] > 0 else '-'} {abs(u[i]):.2f} {_label(params[i])}" for i in top if abs(u[i]) > 0.05)
    return text.lstrip("+ ") + (" + ..." if np.sum(np.abs(u) > 0.05) > 4 else "")


def _check_identified(cov, params, estimate, model_inertia, condition) -> None:
    """Refuse (one line, naming the combination) what the log does not determine (module docstring).

    ``estimate`` maps each parameter to its estimate; ``model_inertia`` (3, 3) is the model's platform inertia, the
    scale of an inertia entry whose diagonal entries are not fitted.
    """
    for col, (kind, i, j) in enumerate(params):
        std = math.sqrt(cov[col, col])
        if i == j and estimate[kind, i, i] <= MAX_RELATIVE_STD**-1 * std:
            what = (f"base direction {i + 1} is not excited enough" if kind in ("stiffness", "damping")
                    else "the platform's motion does not show it")
            raise FlexbaseError(
                f"LOG: not enough excitation: {_label(params[col])} = {estimate[kind, i, i]:.4g} +- {std:.3g} "
                f"is not determined by this log ({what} above the measurement noise; "
                f"condition number {condition:.3g}); nothing identified"
            )

    def diagonal(kind, i):
        if (kind, i, i) in estimate:
            return estimate[kind, i, i]
        return model_inertia[i, i]

    scale = np.array([math.sqrt(diagonal(kind, i) * diagonal(kind, j)) for kind, i, j in params])
    rel = cov / np.outer(scale, scale)
    vals, vecs = np.linalg.eigh(rel)
    if math.sqrt(max(vals[-1], 0.0)) > MAX_RELATIVE_STD:
        raise FlexbaseError(
            f"LOG: not enough excitation: the combination {_combination(vecs[:, -1], params)} has a standard error of "
            f"{100 * math.sqrt(vals[-1]):.0f}% of the parameters' scale (condition number {condition:.3g}); "
            "nothing identified"
        )


class _Platform(dict):
    """The platform parameters the base rows see: parameter -> its index in Pinocchio's 10 dynamic parameters.

    Attributes
    ----------
    platform_joint : int
        Pinocchio joint id of the platform's body (the last mount joint).
    model_mass : float
        The model's platform mass [kg]; ``model_inertia`` (3, 3) its inertia about the platform origin [kg m^2].
    not_seen : list of str
        The parameters the base rows of this mount cannot see (names of :func:`_label`).
    """

    def __init__(self, columns, platform_joint, model_mass, model_inertia, not_seen):
        super().__init__(columns)
        self.platform_joint, self.model_mass, self.model_inertia = platform_joint, model_mass, model_inertia
        self.not_seen = not_seen


def _platform_seen(pm, robot: Robot) -> _Platform:
    """The platform parameters (:data:`PLATFORM_PARAMS`) whose regressor over the base rows is not identically zero.

    Which ones the base rows see is structural (the mount's axes and gravity): the regressor at one generic
    (seeded random) state shows it.
    """
    import pinocchio as pin

    if robot.mount is None:
        raise FlexbaseError(f"--platform: {Path(robot.name).name} has no [mount]; allowed: a robot with a [mount] "
                            "(SPEC section 7), whose platform is the body of the last mount joint")
    model = pm.model
    joint = model.getJointId(robot.mount.joints[-1])
    rng = np.random.default_rng(0)
    x, v, a = rng.normal(size=model.nq), rng.normal(size=model.nv), rng.normal(size=model.nv)
    Y = pin.computeJointTorqueRegressor(model, pm.data, x, v, a)[: robot.k, 10 * (joint - 1) : 10 * joint]
    norms = np.linalg.norm(Y, axis=0)
    visible = {param: c for param, c in PLATFORM_PARAMS.items() if norms[c] > 1e-9 * norms.max()}
    return _Platform(visible, joint, robot.mount.mass, robot.mount.inertia,
                     [_label(param) for param in PLATFORM_PARAMS if param not in visible])


def _base_terms(pm, sig: dict, k: int, columns: list):
    """Pinocchio's terms of the base rows at every filtered sample.

    Returns
    -------
    y : (T, k)
        ``-rnea`` over the base rows [N or N m].
    Y : (T, k, len(columns))
        The joint torque regressor's base rows, its ``columns`` (the dynamic parameters of the platform's body).
    dq_, dv_, M_ : (T, k, k + n)
        The base rows of rnea's derivatives with respect to positions, velocities and accelerations.
    """
    import pinocchio as pin

    model, data = pm.model, pm.data
    T, nv = sig["xi"].shape[0], model.nv
    y, Y = np.empty((T, k)), np.empty((T, k, len(columns)))
    dq_, dv_, M_ = np.empty((T, k, nv)), np.empty((T, k, nv)), np.empty((T, k, nv))
    for t in range(T):
        x = np.concatenate([sig["xi"][t], sig["q"][t]])
        v = np.concatenate([sig["vb"][t], sig["dq"][t]])
        a = np.concatenate([sig["ab"][t], sig["ddq"][t]])
        y[t] = -pin.rnea(model, data, x, v, a)[:k]
        dtq, dtv, M = pin.computeRNEADerivatives(model, data, x, v, a)
        dq_[t], dv_[t], M_[t] = dtq[:k], dtv[:k], M[:k]
        if columns:
            Y[t] = pin.computeJointTorqueRegressor(model, data, x, v, a)[:k, columns]
    return y, Y, dq_, dv_, M_


def _regressor_sensitivities(pm, sig: dict, k: int, columns: list, step: float = 1e-6) -> dict:
    """Derivatives of the platform columns of the base rows' regressor (:func:`_base_terms`) with respect to the base
    signals: ``{"xi", "vb", "ab"}`` -> (T, k, len(columns), k), central differences of ``step`` (exact for vb, ab: the
    regressor is quadratic in vb and linear in ab)."""
    import pinocchio as pin

    model, data = pm.model, pm.data
    T = sig["xi"].shape[0]
    out = {s: np.empty((T, k, len(columns), k)) for s in ("xi", "vb", "ab")}
    for t in range(T):
        state = {"xi": np.concatenate([sig["xi"][t], sig["q"][t]]), "vb": np.concatenate([sig["vb"][t], sig["dq"][t]]),
                 "ab": np.concatenate([sig["ab"][t], sig["ddq"][t]])}
        for s in out:
            for axis in range(k):
                pair = []
                for sign in (1.0, -1.0):
                    moved = dict(state)
                    moved[s] = state[s].copy()
                    moved[s][axis] += sign * step
                    pair.append(pin.computeJointTorqueRegressor(model, data, moved["xi"], moved["vb"], moved["ab"])
                                [:k, columns])
                out[s][t, :, :, axis] = (pair[0] - pair[1]) / (2 * step)
    return out


def _platform_result(seen: _Platform, estimate: dict, std: np.ndarray, params) -> dict:
    """The ``--platform`` part of the ``--json`` object: mass [kg] and inertia about the platform origin [kg m^2]
    (3 x 3, None where the base rows do not see an entry) with standard errors, and what is not seen."""
    out = {"platform_mass": None, "platform_mass_std": None,
           "platform_inertia": [[None] * 3 for _ in range(3)], "platform_inertia_std": [[None] * 3 for _ in range(3)]}
    for param in seen:
        kind, i, j = param
        value, error = float(estimate[param]), float(std[params.index(param)])
        if kind == "platform_mass":
            out["platform_mass"], out["platform_mass_std"] = value, error
        else:
            out["platform_inertia"][i][j] = out["platform_inertia"][j][i] = value
            out["platform_inertia_std"][i][j] = out["platform_inertia_std"][j][i] = error
    out["platform_not_seen"] = seen.not_seen
    return out


@dataclass
class FreeDecay:
    """Per-axis natural frequency and damping ratio from a free-decay log.

    Attributes
    ----------
    frequency_hz, frequency_hz_std, damping_ratio, damping_ratio_std : ndarray, shape (k,)
    stiffness, damping : ndarray, shape (k, k)
        Diagonal K_b, D_b implied with the model's H_b at the held pose.
    stiffness_std, damping_std : ndarray, shape (k, k)
    residual_rms : float
        RMS of the sinusoid fits' residual [m or rad].
    """

    frequency_hz: np.ndarray
    frequency_hz_std: np.ndarray
    damping_ratio: np.ndarray
    damping_ratio_std: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    stiffness_std: np.ndarray
    damping_std: np.ndarray
    residual_rms: float
    source: str = "log"

    def as_json(self) -> dict:
        """The ``--json --free-decay`` object."""
        return {key: (value.tolist() if isinstance(value, np.ndarray) else value)
                for key, value in self.__dict__.items() if key != "source"}


def free_decay(log: MeasuredLog, robot: Robot) -> FreeDecay:
    """Fit a decaying sinusoid to each base axis of a free-decay log (module docstring).

    Raises
    ------
    FlexbaseError
        When the arm moves (a joint's range exceeds :data:`HELD_RANGE_RAD`) or an axis does not oscillate.
    """
    import pinocchio as pin
    from scipy.optimize import curve_fit

    from ..dynamics.pinocchio import build_pinocchio

    span = np.ptp(log.q, axis=0)
    if np.max(span) > HELD_RANGE_RAD:
        j = int(np.argmax(span))
        raise FlexbaseError(
            f"q_{j + 1}: the arm must be held still for --free-decay; the joint moves over {span[j]:.3g} rad "
            f"(allowed: at most {HELD_RANGE_RAD:g} rad)"
        )
    pm = build_pinocchio(robot)
    H_b = pin.crba(pm.model, pm.data, np.concatenate([np.zeros(robot.k), log.q.mean(axis=0)]))[: robot.k, : robot.k]
    t = log.t - log.t[0]
    out = {key: np.zeros(robot.k) for key in ("f", "f_std", "z", "z_std", "K_std", "D_std")}
    K, D = np.zeros((robot.k, robot.k)), np.zeros((robot.k, robot.k))
    squares = 0.0

    def model(t, a, b, c, sigma, wd):
        return np.exp(-sigma * t) * (a * np.cos(wd * t) + b * np.sin(wd * t)) + c

    for i in range(robot.k):
        x = log.xi[:, i]
        spectrum = np.abs(np.fft.rfft(x - x.mean()))
        freqs = np.fft.rfftfreq(x.size, log.dt)
        peak = int(np.argmax(spectrum[1:])) + 1
        if peak >= freqs.size - 1 or spectrum[peak] < 10 * np.median(spectrum[1:]):
            raise FlexbaseError(
                f"xi_{i + 1}: base direction {i + 1} does not oscillate in the log; --free-decay needs a released, "
                "decaying oscillation on every axis"
            )
        guess = (x[0] - x.mean(), 0.0, x.mean(), 1.0 / max(t[-1], 1e-9), 2 * np.pi * freqs[peak])
        try:
            theta, cov = curve_fit(model, t, x, p0=guess, maxfev=20000)
        except RuntimeError:
            raise FlexbaseError(f"xi_{i + 1}: no decaying sinusoid fits base direction {i + 1}") from None
        sigma, wd = theta[3], abs(theta[4])
        wn = math.hypot(wd, sigma)
        jac = np.array([[0.0, 0.0, 0.0, sigma / wn, wd / wn], [0.0, 0.0, 0.0, wd**2 / wn**3, -sigma * wd / wn**3]])
        c2 = jac @ cov @ jac.T  # (wn, zeta) covariance, delta method
        out["f"][i], out["f_std"][i] = wn / (2 * np.pi), math.sqrt(c2[0, 0]) / (2 * np.pi)
        out["z"][i], out["z_std"][i] = sigma / wn, math.sqrt(c2[1, 1])
        m = H_b[i, i]
        gk, gd = np.array([2 * m * wn, 0.0]), np.array([2 * m * sigma / wn, 2 * m * wn])
        K[i, i], D[i, i] = m * wn**2, 2 * m * sigma
        out["K_std"][i] = math.sqrt(gk @ c2 @ gk)
        out["D_std"][i] = math.sqrt(gd @ c2 @ gd)
        squares += float(np.sum((x - model(t, *theta)) ** 2))
    return FreeDecay(frequency_hz=out["f"], frequency_hz_std=out["f_std"], damping_ratio=out["z"],
                     damping_ratio_std=out["z_std"], stiffness=K, damping=D, stiffness_std=np.diag(out["K_std"]),
                     damping_std=np.diag(out["D_std"]), residual_rms=math.sqrt(squares / (robot.k * t.size)),
                     source=log.source)


def report(result, robot: Robot) -> str:
    """The text ``flexbase identify`` prints: estimates +- standard errors, the fit residual and how it was obtained."""
    from ..robots.urdf import prismatic_mask

    prismatic = prismatic_mask(robot)
    units = {
        "stiffness": ["N/m" if p else "N m/rad" for p in prismatic],
        "damping": ["N s/m" if p else "N m s/rad" for p in prismatic],
    }
    lines = []
    if isinstance(result, FreeDecay):
        lines.append(f"free decay of {result.source}: a decaying sinusoid per base direction (arm held still)")
        for i in range(robot.k):
            lines.append(
                f"  base {i + 1}: f = {result.frequency_hz[i]:.5g} +- {result.frequency_hz_std[i]:.2g} Hz, "
                f"damping ratio {result.damping_ratio[i]:.4g} +- {result.damping_ratio_std[i]:.2g}; with H_b of the "
                f"model: K = {result.stiffness[i, i]:.6g} +- {result.stiffness_std[i, i]:.3g}, "
                f"D = {result.damping[i, i]:.4g} +- {result.damping_std[i, i]:.3g} "
                f"({units['stiffness'][i]}, {units['damping'][i]})"
            )
        lines.append(f"residual rms of the fits: {result.residual_rms:.3g} (m or rad)")
        return "\n".join(lines)
    lines.append(
        f"{result.source}: {result.rows} samples fitted ({'diagonal' if result.diagonal else 'full symmetric'} K_b, "
        f"D_b), Gaussian kernel of {result.width_s:.3g} s standard deviation "
        f"({result.window} samples); {'ab' if 'vb_1' in result.noise_std else 'vb, ab'} and ddq are its derivatives"
    )
    lines.append("  noise std estimated per column: " + ", ".join(f"{c} {v:.2g}" for c, v in result.noise_std.items()))
    for kind, value, std in (
        ("stiffness", result.stiffness, result.stiffness_std),
        ("damping", result.damping, result.damping_std),
    ):
        lines.append(f"{kind} (estimate +- standard error; rows in {', '.join(units[kind])}):")
        for i in range(robot.k):
            lines.append("  " + "  ".join(f"{value[i, j]:12.6g} +- {std[i, j]:<9.2g}" for j in range(robot.k)))
    if result.platform:
        pl = result.platform
        if pl["platform_mass"] is not None:
            lines.append(f"platform mass {pl['platform_mass']:.6g} +- {pl['platform_mass_std']:.2g} kg")
        for (_, i, j) in (param for param in PLATFORM_PARAMS if param[0] == "platform_inertia"):
            if pl["platform_inertia"][i][j] is not None:
                lines.append(f"platform inertia[{i + 1}][{j + 1}] {pl['platform_inertia'][i][j]:.6g} +- "
                             f"{pl['platform_inertia_std'][i][j]:.2g} kg m^2 (about the platform origin)")
        if pl["platform_not_seen"]:
            lines.append("not seen by the base rows of this mount (the model's values kept): "
                         + ", ".join(pl["platform_not_seen"]))
    lines.append(
        f"residual rms {result.residual_rms:.3g} (N or N m): its variance is {result.noise_ratio:.2f} times what "
        f"the measurement noise explains{' (standard errors scaled up to match)' if result.noise_ratio > 1 else ''}; "
        f"condition number {result.condition_number:.3g}"
    )
    return "\n".join(lines)


def write_identified(robot: Robot, result, out, command: str = "flexbase identify") -> Path:
    """Write a robot TOML: ``robot`` with the identified K_b and D_b (an :class:`Identification` or :class:`FreeDecay`).

    A preset becomes ``preset = NAME`` with one ``[[base]]`` table per direction; a robot TOML is copied with its
    ``[[base]]`` rows replaced (its ``urdf`` path made to work from the new file's folder).  The file is written
    whole or not at all.

    Returns
    -------
    Path
        The file written.
    """
    from ..files import read_toml

    out = Path(out)
    if out.suffix != ".toml":
        raise FlexbaseError(f"--out: {out} must be a .toml file (a robot TOML)")
    if not out.parent.is_dir():
        raise FlexbaseError(f"--out: the folder {out.parent} does not exist")
    rows = [{"stiffness": result.stiffness[i].tolist(), "damping": result.damping[i].tolist()} for i in range(robot.k)]
    data = {"preset": robot.name}
    if robot.name not in PRESETS:
        source = Path(robot.name)
        data = read_toml(source, "robot")
    if "preset" in data:
        data = {"preset": data["preset"], "base": rows}
    else:
        urdf = str(data["urdf"])
        if not Path(urdf).is_absolute() and ":" not in urdf:
            data["urdf"] = os.path.relpath((source.parent / urdf).resolve(), out.resolve().parent)
        if "mount" in data:  # SPEC section 7: the mount's k x k matrices
            data["mount"].update(stiffness=result.stiffness.tolist(), damping=result.damping.tolist())
            platform = getattr(result, "platform", None)
            if platform:  # the identified entries over the model's
                if platform["platform_mass"] is not None:
                    data["mount"]["mass"] = platform["platform_mass"]
                inertia = robot.mount.inertia.copy()
                fitted = np.array(platform["platform_inertia"], dtype=float)
                inertia[np.isfinite(fitted)] = fitted[np.isfinite(fitted)]
                data["mount"]["inertia"] = inertia.tolist()
        else:
            data["base"] = [{**old, **new} for old, new in zip(data["base"], rows)]
    platform = getattr(result, "platform", None)
    header = (
        f"# {Path(robot.name).name} with the mount identified by {command} from {result.source}\n"
        + (f"# platform: {platform}\n" if platform else "") +
        f"# stiffness std: {np.asarray(result.stiffness_std).tolist()}\n# damping std: "
        f"{np.asarray(result.damping_std).tolist()}\n"
    )
    tmp = out.with_name(out.name + ".partial")
    tmp.write_text(header + _toml(data))
    os.replace(tmp, out)
    return out


def _toml(data: dict, prefix: str = "") -> str:
    """TOML text of a robot file's dict: scalars, strings, lists, tables and arrays of tables."""
    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(float(v)) if isinstance(v, float) else str(v)

    plain = [
        f"{k} = {value(v)}"
        for k, v in data.items()
        if not isinstance(v, dict) and not (isinstance(v, list) and v and isinstance(v[0], dict))
    ]
    parts = ["\n".join(plain) + "\n"]
    for k, v in data.items():
        if isinstance(v, dict):
            parts.append(f"\n[{prefix}{k}]\n" + _toml(v, f"{prefix}{k}."))
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            parts.extend(f"\n[[{prefix}{k}]]\n" + _toml(item, f"{prefix}{k}.") for item in v)
    return "".join(parts)
