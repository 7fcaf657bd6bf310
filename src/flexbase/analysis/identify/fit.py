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
signals is not the smoothed equation) is in the standard errors (below); it is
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
``(A^T A - E[dA^T dA]) theta = A^T y - E[dA^T dy]``.

Two systematic errors are added to that covariance (as outer products of
their effect on theta).  The derivative filter's: the equation of smoothed
signals is not the smoothed equation for the arm's nonlinear terms; the
difference is estimated against the equation of a kernel a quarter as wide,
smoothed by the kernel that makes up the width (:func:`_filter_error`), and
carried through the least squares.  The model's, for a diagonal fit: the
difference to the full fit's diagonal entries, less what the noise of that
difference explains (:func:`_systematic`).  When the residual is larger than
the propagated noise and the filter's error explain (an arm model that does
not match), the noise part is scaled by the ratio, and the report says so.

Excitation.  What the log does not determine is left to the model, named
(``not_determined``), not refused (:func:`_determined`): the directions of
the regressor's signal part (``A^T A`` less its expected noise part
``E[dA^T dA]``, columns scaled to unit norm) whose eigenvalue is not above
1 / :data:`MAX_CONDITION`^2 of the largest, and the directions whose standard
error exceeds :data:`MAX_RELATIVE_STD` of the parameters' scale.  A log that
determines nothing is refused.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ...errors import FlexbaseError
from ...robots.model import Robot
from .log import MeasuredLog

#: Standard deviation of the Gaussian smoothing kernel [s] and where it is cut [kernel widths].
WIDTH_S = 0.01
#: The kernel's default with ``platform`` [s]: the smoothing's own error (module docstring) is O(width^2).
PLATFORM_WIDTH_S = 0.005
KERNEL_CUT = 8.0
#: Where the two kernels of the filter's error estimate are cut [kernel widths] (weight e^-21 there): their reach
#: (a quarter width and the rest) is then within the fit's, so the estimate covers every fitted row.
ERROR_CUT = 6.5
#: Savitzky-Golay window [samples] and polynomial order of the noise estimate.
NOISE_WINDOW = 15
POLYORDER = 4
#: A parameter combination whose standard error exceeds this share of the estimates' scale is refused.
MAX_RELATIVE_STD = 1.0 / 3.0
#: Largest condition number of the excitation (the regressor's signal part, unit-norm columns) accepted.
MAX_CONDITION = 1.0e3
#: The platform's inertial parameters (``--platform``), the mount's model of it (SPEC section 7: its centre of mass at
#: its origin): name -> index in Pinocchio's dynamic parameters of a body, ``[m, mc_x, mc_y, mc_z, I_xx, I_xy, I_yy,
#: I_xz, I_yz, I_zz]`` (inertia about the body origin, in its frame).
PLATFORM_PARAMS = {("platform_mass", 0, 0): 0, ("platform_inertia", 0, 0): 4, ("platform_inertia", 0, 1): 5,
                   ("platform_inertia", 1, 1): 6, ("platform_inertia", 0, 2): 7, ("platform_inertia", 1, 2): 8,
                   ("platform_inertia", 2, 2): 9}
PLATFORM_KINDS = ("platform_mass", "platform_inertia")


class _Filter:
    """The signal filter of a log (Gaussian kernel and its exact derivatives, interior rows only) and its noise
    estimate.

    The smoothed signal is ``x~(t) = sum_s kappa(t - t_s) x_s`` with a Gaussian ``kappa`` of standard deviation
    ``width_s`` [s] (normalised to unit sum, cut at +-:data:`KERNEL_CUT` widths); velocities and accelerations are
    the derivatives of that one function (with the cut kernel's moments, so exact on parabolas).  So the linear terms
    of eq. (1) stay balanced however fast the
    base vibrates: every term is smoothed alike.
    """

    def __init__(self, dt: float, rows: int, width_s: float, cut: float = KERNEL_CUT):
        from scipy.signal import savgol_coeffs

        if rows < 9:
            raise FlexbaseError(f"LOG: {rows} rows are too few for any filter window; allowed: at least 9 rows (a "
                                "third of them for the shortest window, 3 samples)")
        widest = (rows // 3 - 1) // 2 * dt / cut  # a window of at most a third of the rows
        if cut * width_s / dt > rows:  # before rounding it to samples: 1e308 s is no whole number
            raise FlexbaseError(f"--width: {width_s:g} s is a filter window longer than the log ({rows} rows of "
                                f"{dt:.4g} s); allowed: at most {widest:.4g} s (a window of a third of the rows)")
        self.dt, self.width_s = dt, width_s
        self.h = max(1, math.ceil(cut * width_s / dt))
        self.w = 2 * self.h + 1
        if rows < 3 * self.w:
            raise FlexbaseError(f"LOG: {rows} rows are too few for the filter window of {self.w} samples "
                                f"({self.w * dt:.4g} s, --width {width_s:g} s); allowed: at least {3 * self.w} rows, "
                                f"or --width at most {widest:.4g} s")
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
    condition_number : float or None
        Of the regressor's signal part, unit-norm columns (module docstring); None when that is not positive definite.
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
    not_determined : list of str
        The parameter combinations the log does not determine (the model's values kept along them), least determined
        first; see :func:`_determined`.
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
    not_determined: list = field(default_factory=list)

    def as_json(self) -> dict:
        """The ``--json`` object (SPEC section 7), with the ``platform`` keys when the platform was fitted and
        ``not_determined`` when the log leaves some combination to the model."""
        return {"stiffness": self.stiffness.tolist(), "damping": self.damping.tolist(),
                "stiffness_std": self.stiffness_std.tolist(), "damping_std": self.damping_std.tolist(),
                "residual_rms": self.residual_rms, "condition_number": self.condition_number, **(self.platform or {}),
                **({"not_determined": self.not_determined} if self.not_determined else {})}


def identify(log: MeasuredLog, robot: Robot, diagonal: bool = False, width_s: float | None = None,
             platform: bool = False) -> Identification:
    """Fit K_b and D_b to the base rows of eq. (1) over ``log`` (module docstring).

    Parameters
    ----------
    log : MeasuredLog
    robot : Robot
        The arm's model; its K_b and D_b (and platform) are kept along the directions the log does not determine.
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
        When the log determines no parameter combination at all, or ``platform`` is asked of a robot without a
        ``[mount]``.
    """
    from ...dynamics.pinocchio import build_pinocchio

    k, N = robot.k, log.t.size
    width_s = (PLATFORM_WIDTH_S if platform else WIDTH_S) if width_s is None else width_s
    if not (math.isfinite(width_s) and width_s >= log.dt):  # the filter error's kernels go down to half of it
        raise FlexbaseError(f"--width: must be a finite number of seconds >= {log.dt:.4g} (the log's sample "
                            f"interval: the kernel must reach the neighbouring samples), got {width_s:g}")
    filt = _Filter(log.dt, N, width_s)
    # per measured column: [(derivative order, signal)], signals xi, vb, ab, q, dq, ddq
    raw = {"xi": log.xi, "q": log.q, "dq": log.dq}
    uses = {"xi": [(0, "xi"), (2, "ab")] + ([] if log.vb is not None else [(1, "vb")]), "q": [(0, "q"), (2, "ddq")],
            "dq": [(0, "dq")]}
    if log.vb is not None:
        raw["vb"], uses["vb"] = log.vb, [(0, "vb")]
    pm = build_pinocchio(robot)
    seen = _platform_seen(pm, robot) if platform else {}
    columns = [10 * (seen.platform_joint - 1) + c for c in seen.values()] if seen else []
    sig = {s: filt.apply(raw[c], d) for c, ds in uses.items() for d, s in ds}
    y, Y, dq_, dv_, M_ = _base_terms(pm, sig, k, columns)
    data = _Data(k=k, N=N, filt=filt, raw=raw, uses=uses, sig=sig, y=y, Y=Y,
                 dy=_sensitivities(dq_, dv_, M_, k), sigma={c: filt.noise_std(raw[c]) for c in uses}, pm=pm, seen=seen,
                 dY=_regressor_sensitivities(pm, sig, k, columns) if seen else None)
    params = _parameters(k, diagonal) + list(seen)
    fit = _fit(data, params)
    theta, A = fit["theta"], fit["A"]
    # the derivative filter's error: the equation of smoothed signals against the smoothed equation (module docstring)
    error = _filter_error(data, theta[len(params) - len(seen):])
    filter_error = fit["B"] @ np.einsum("tip,ti->p", A, error)
    resid = y - np.einsum("tip,p->ti", A, theta)
    ratio = float(np.sum(resid**2) / max(np.sum(fit["predicted"] + error**2), 1e-300))
    cov = fit["cov_noise"] * max(1.0, ratio) + np.outer(filter_error, filter_error)
    if diagonal:  # the error of the diagonal model: the full fit's diagonal entries (module docstring)
        full = _parameters(k, False) + list(seen)
        nested = [full.index(param) for param in params]
        wide = _fit(data, full)
        cov = cov + _systematic(theta - wide["theta"][nested], wide["cov_noise"][np.ix_(nested, nested)]
                                - fit["cov_noise"])
    theta, cov, not_determined = _determined(theta, cov, params, robot, fit["condition"], fit["swamped"])
    estimate = {param: value for param, value in zip(params, theta + _prior(params, robot)[1])}  # platform: totals
    K, D = _matrices(theta, params, k)
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    K_std, D_std = _matrices(std, params, k)
    resid = y - np.einsum("tip,p->ti", A, theta)
    return Identification(
        stiffness=K,
        damping=D,
        stiffness_std=K_std,
        damping_std=D_std,
        residual_rms=float(np.sqrt(np.mean(resid**2))),
        condition_number=fit["condition"],
        noise_std={f"{c}_{j + 1}": float(s[j]) for c, s in data.sigma.items() for j in range(s.size)},
        noise_ratio=ratio,
        width_s=width_s,
        window=filt.w,
        dt=log.dt,
        rows=N - 2 * filt.h,
        diagonal=diagonal,
        source=log.source,
        platform=_platform_result(seen, estimate, std, params) if seen else None,
        not_determined=not_determined,
    )


@dataclass(frozen=True, eq=False)
class _Data:
    """What every fit of one log shares: the filter, the measured columns (``raw``) and which filtered signals each
    gives (``uses``: column -> [(derivative order, signal)]), the filtered signals (``sig``, (T, width) each), the
    base rows' left-hand side ``y`` (T, k) and platform regressor ``Y`` (T, k, platform columns), the sensitivities of
    ``y`` to each signal (``dy``: signal -> (T, k, width)), the noise std of each column (``sigma``), the Pinocchio
    model, the platform parameters seen and the sensitivities of ``Y`` (:func:`_regressor_sensitivities`)."""

    k: int
    N: int
    filt: _Filter
    raw: dict
    uses: dict
    sig: dict
    y: np.ndarray
    Y: np.ndarray
    dy: dict
    sigma: dict
    pm: object
    seen: dict
    dY: dict | None


def _sensitivities(dq_, dv_, M_, k: int) -> dict:
    """The sensitivities of ``y = -rnea_b`` to each filtered signal (T, k, width), from rnea's derivatives."""
    return {"xi": -dq_[:, :, :k], "q": -dq_[:, :, k:], "vb": -dv_[:, :, :k], "dq": -dv_[:, :, k:], "ab": -M_[:, :, :k],
            "ddq": -M_[:, :, k:]}


def _regressor(data: _Data, params) -> np.ndarray:
    """The regressor A (T, k, p) of ``params`` over the base rows: ``y = A theta``."""
    T, k, p, n_seen = data.y.shape[0], data.k, len(params), len(data.seen)
    A = np.zeros((T, k, p))
    for col, (kind, i, j) in enumerate(params):
        if kind in PLATFORM_KINDS:
            A[:, :, col] = data.Y[:, :, col - p + n_seen]
            continue
        z = data.sig["xi"] if kind == "stiffness" else data.sig["vb"]
        A[:, i, col] += z[:, j]
        if i != j:
            A[:, j, col] += z[:, i]
    return A


def _fit(data: _Data, params) -> dict:
    """Least squares of ``params`` with the noise compensation and the noise's covariance (module docstring).

    Returns
    -------
    dict
        ``theta`` (p,) the estimate; ``A`` (T, k, p) the regressor; ``B`` (p, p) the inverse of its signal Gram;
        ``cov_noise`` (p, p) the covariance the measurement noise gives; ``predicted`` (T, k) the variance of the
        residual it gives; ``condition`` the signal Gram's condition number (unit-norm columns; None when it is not
        positive definite); ``swamped`` (p, m) the parameter directions without signal above the noise.
    """
    import pinocchio as pin

    k, N, filt, uses, sigma, seen = data.k, data.N, data.filt, data.uses, data.sigma, data.seen
    p, T = len(params), data.y.shape[0]
    A = _regressor(data, params)
    A2, y2 = A.reshape(T * k, p), data.y.reshape(T * k)
    norms = np.linalg.norm(A2, axis=0)
    if np.any(norms == 0):
        raise FlexbaseError(
            f"LOG: not enough excitation: {_label(params[int(np.argmin(norms))])} has an all-zero regressor "
            "(the base does not move in that direction); nothing identified"
        )
    dy = data.dy
    # noise on the regressor: its expected Gram E[dA^T dA] and its correlation with the noise of y, E[dA^T dy]
    vb_from = ("vb", 0) if "vb" in uses else ("xi", 1)
    # the regressor's entries that carry noise: (column, row, raw column, its index, derivative, d entry / d signal)
    entries = []
    for col, (kind, i, j) in enumerate(params):
        if kind not in PLATFORM_KINDS:
            c, dz = ("xi", 0) if kind == "stiffness" else vb_from
            entries += [(col, row, c, other, dz, np.ones(T)) for row, other in {(i, j), (j, i)}]
    if seen:
        for s, (c, dz) in {"xi": ("xi", 0), "vb": vb_from, "ab": ("xi", 2)}.items():
            for pc, row, other in np.ndindex(len(seen), k, k):
                g = data.dY[s][:, row, pc, other]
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
    vals, vecs = np.linalg.eigh(gram / np.outer(norms, norms))
    condition = float(math.sqrt(vals[-1] / vals[0])) if vals[0] > 0 else None
    # its inverse without the directions the noise swamps (no signal above it, or beyond MAX_CONDITION): those are
    # not determined, and the estimate has no component along them
    swamped = vals <= max(vals[-1], 0.0) / MAX_CONDITION**2
    B = (vecs[:, ~swamped] / vals[~swamped]) @ vecs[:, ~swamped].T / np.outer(norms, norms)
    theta = B @ (A2.T @ y2 - E_Ay)
    if seen:  # the model with the identified platform: the sensitivities below are those of the true equation
        model = data.pm.model.copy()
        joint = seen.platform_joint
        dyn = model.inertias[joint].toDynamicParameters()
        for column, value in zip(seen.values(), theta[p - len(seen):]):  # the body also carries the links fixed to
            dyn[column] += value                                          # the platform
        model.inertias[joint] = pin.Inertia.FromDynamicParameters(dyn)
        dy = _sensitivities(*_base_terms(replace(data.pm, model=model, data=model.createData()), data.sig, k, [])[2:],
                            k)
    sens = {**{s: -v for s, v in dy.items()}, "xi": None, "vb": None}  # of r = A theta - y
    K, D = _matrices(theta, params, k)
    sens["xi"], sens["vb"] = K - dy["xi"], D - dy["vb"]
    info, predicted = np.zeros((p, p)), np.zeros((T, k))
    for c, ds in uses.items():
        for j in range(data.raw[c].shape[1]):
            h = sum(filt.transpose(np.einsum("tip,ti->tp", A, sens[s][:, :, j]), d, N) for d, s in ds)
            info += sigma[c][j] ** 2 * h.T @ h
            S = np.stack([sens[s][:, :, j] for _, s in ds], axis=-1)  # (T, k, len(ds))
            G = filt.gram[np.ix_([d for d, _ in ds], [d for d, _ in ds])]
            predicted += sigma[c][j] ** 2 * np.einsum("tia,ab,tib->ti", S, G, S)
    return {"theta": theta, "A": A, "B": B, "cov_noise": B @ info @ B, "predicted": predicted, "condition": condition,
            "swamped": vecs[:, swamped] / norms[:, None]}


def _filter_error(data: _Data, platform: np.ndarray) -> np.ndarray:
    """The derivative filter's error in the base rows (T, k): the equation of the smoothed signals less the smoothed
    equation (0 on any row at the ends that the estimate's kernels, cut at :data:`ERROR_CUT`, do not reach).

    The smoothed equation is taken as that of a kernel a quarter as wide, smoothed by the kernel that makes up the
    difference (Gaussians compose): its own error is 1/16 of the one estimated, and the measurement noise, which both
    pass alike (the linear terms), cancels.  Only the nonlinear terms enter: the arm's and the fitted platform's
    (``platform``: its parameters' differences from the model); K_b xi and D_b vb commute with the filter.
    """
    k, N, filt, dt = data.k, data.N, data.filt, data.filt.dt
    narrow = _Filter(dt, N, max(filt.width_s / 4, dt / 2), ERROR_CUT)
    smooth = _Filter(dt, N - 2 * narrow.h, math.sqrt(filt.width_s**2 - narrow.width_s**2), ERROR_CUT)
    sig = {s: narrow.apply(data.raw[c], d) for c, ds in data.uses.items() for d, s in ds}
    columns = [10 * (data.seen.platform_joint - 1) + c for c in data.seen.values()] if data.seen else []
    y, Y = _base_terms(data.pm, sig, k, columns, derivatives=False)
    smoothed = smooth.apply(y - Y @ platform, 0)
    edge = narrow.h + smooth.h - filt.h  # the fit's row of smoothed[0] (<= 0 but for rounding)
    T = data.y.shape[0]
    lo, hi = max(edge, 0), min(T, edge + smoothed.shape[0])
    error = np.zeros((T, k))
    error[lo:hi] = (data.y - data.Y @ platform)[lo:hi] - smoothed[lo - edge : hi - edge]
    return error


def _systematic(difference: np.ndarray, noise_cov: np.ndarray) -> np.ndarray:
    """The covariance (p, p) of a systematic error estimated by ``difference`` (p,), less what its own noise
    (``noise_cov``, (p, p)) explains: per parameter ``max(0, d^2 - var)``, along the difference's direction."""
    share = np.sqrt(np.maximum(0.0, 1.0 - np.diag(noise_cov) / np.maximum(difference**2, 1e-300)))
    shrunk = difference * share
    return np.outer(shrunk, shrunk)


def _model_value(robot: Robot, param) -> float:
    """The model's value of a parameter: its K_b, D_b entry, platform mass [kg] or inertia entry [kg m^2]."""
    kind, i, j = param
    if kind == "platform_mass":
        return float(robot.mount.mass)
    return float({"stiffness": robot.K_b, "damping": robot.D_b, "platform_inertia": getattr(robot.mount, "inertia",
                                                                                                 None)}[kind][i, j])


def _prior(params, robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """The model's ``theta`` (p,): its K_b, D_b entries, and 0 for the platform's parameters (``theta`` holds their
    differences from the model); and the offset (p,) from ``theta`` to the values (the model's platform values)."""
    model = np.array([_model_value(robot, param) for param in params])
    platform = np.array([kind in PLATFORM_KINDS for kind, _, _ in params], dtype=bool)
    return np.where(platform, 0.0, model), np.where(platform, model, 0.0)


def _determined(theta: np.ndarray, cov: np.ndarray, params, robot: Robot, condition, swamped: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, list]:
    """What the log determines: the estimate and its covariance there, the model's values along the directions it
    does not determine, and those directions.

    Not determined are the directions without signal above the noise (``swamped``, (p, m)) and, of the others, each
    eigenvector of the covariance relative to the parameters' scale whose standard error exceeds
    :data:`MAX_RELATIVE_STD` of it.  A parameter's scale is ``sqrt(s_i s_j)`` with ``s_i`` the larger of the model's
    magnitude of its kind's diagonal entry ``(i, i)`` and the estimate's, when that is more than 3 standard errors.
    Along the directions not determined the estimate is replaced by the model's values (its K_b, D_b; the platform's
    ``theta``, a difference from the model, by 0); the others are independent of those (eigenvectors of the relative
    covariance), so what the log determines keeps its estimate and covariance.

    Returns
    -------
    theta : (p,)
    cov : (p, p)
        The covariance without the swamped directions: along those the model's values come with no error (the log
        has nothing to say about them); along the other directions not determined it is the log's (more than
        :data:`MAX_RELATIVE_STD` of the scale, which is why the model's values are kept).
    not_determined : list of str
        The directions not determined, as combinations of the parameters (:func:`_combination`): those without
        signal first, then the others, least determined first.

    Raises
    ------
    FlexbaseError
        When the log determines no direction at all.
    """
    prior, offset = _prior(params, robot)
    values = dict(zip(params, theta + offset))
    significant = {param: abs(v) if abs(v) > 3 * math.sqrt(max(cov[c, c], 0.0)) else 0.0
                   for c, (param, v) in enumerate(values.items())}

    def diagonal(kind, i):
        return max(significant.get((kind, i, i), 0.0), abs(_model_value(robot, (kind, i, i))), 1e-300)

    scale = np.array([math.sqrt(diagonal(kind, i) * diagonal(kind, j)) for kind, i, j in params])
    # an orthonormal basis (relative units) of the swamped directions and one of the rest
    basis = np.linalg.svd(swamped / scale[:, None], full_matrices=True)[0] if swamped.size else np.eye(len(params))
    W, Q = basis[:, : swamped.shape[1]], basis[:, swamped.shape[1]:]
    relative = Q.T @ (cov / np.outer(scale, scale)) @ Q
    vals, vecs = np.linalg.eigh(relative)
    loose = np.sqrt(np.maximum(vals, 0.0)) > MAX_RELATIVE_STD
    U = np.column_stack([W, Q @ vecs[:, loose][:, ::-1]])
    not_determined = [_combination(U[:, c], params) for c in range(U.shape[1])]
    if np.all(loose):
        raise FlexbaseError(
            f"LOG: not enough excitation: the log determines no combination of the parameters above the measurement "
            f"noise (condition number {condition if condition is not None else math.inf:.3g}): not "
            f"{'; '.join(not_determined)}; nothing identified"
        )
    z = (theta - prior) / scale
    theta = prior + scale * (z - U @ (U.T @ z))
    return theta, np.outer(scale, scale) * (Q @ relative @ Q.T), not_determined


def _combination(u: np.ndarray, params) -> str:
    """A parameter direction as text: its (at most four) largest coefficients, scaled to a largest of 1, with their
    names."""
    u = u / u[np.argmax(np.abs(u))]
    top = sorted(np.argsort(-np.abs(u))[:4])
    text = " ".join(f"{'+' if u[i] > 0 else '-'} {abs(u[i]):.2f} {_label(params[i])}" for i in top if abs(u[i]) > 0.05)
    return text.lstrip("+ ") + (" + ..." if np.sum(np.abs(u) > 0.05) > 4 else "")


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


def _base_terms(pm, sig: dict, k: int, columns: list, derivatives: bool = True):
    """Pinocchio's terms of the base rows at every filtered sample.

    Returns
    -------
    y : (T, k)
        ``-rnea`` over the base rows [N or N m].
    Y : (T, k, len(columns))
        The joint torque regressor's base rows, its ``columns`` (the dynamic parameters of the platform's body).
    dq_, dv_, M_ : (T, k, k + n)
        The base rows of rnea's derivatives with respect to positions, velocities and accelerations (not computed nor
        returned without ``derivatives``).
    """
    import pinocchio as pin

    model, data = pm.model, pm.data
    T, nv = sig["xi"].shape[0], model.nv
    y, Y = np.empty((T, k)), np.empty((T, k, len(columns)))
    dq_, dv_, M_ = (np.empty((T, k, nv)) for _ in range(3)) if derivatives else (None, None, None)
    for t in range(T):
        x = np.concatenate([sig["xi"][t], sig["q"][t]])
        v = np.concatenate([sig["vb"][t], sig["dq"][t]])
        a = np.concatenate([sig["ab"][t], sig["ddq"][t]])
        y[t] = -pin.rnea(model, data, x, v, a)[:k]
        if derivatives:
            dtq, dtv, M = pin.computeRNEADerivatives(model, data, x, v, a)
            dq_[t], dv_[t], M_[t] = dtq[:k], dtv[:k], M[:k]
        if columns:
            Y[t] = pin.computeJointTorqueRegressor(model, data, x, v, a)[:k, columns]
    return (y, Y, dq_, dv_, M_) if derivatives else (y, Y)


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

