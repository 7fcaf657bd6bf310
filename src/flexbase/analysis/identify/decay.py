"""Free decay (:func:`free_decay`, ``flexbase identify --free-decay``).  The arm held still and the base
released: each ``xi_i`` is fitted (nonlinear least squares) by a decaying
sinusoid ``exp(-sigma t) (a cos(w_d t) + b sin(w_d t)) + c``, giving the
axis' natural frequency ``f = sqrt(w_d^2 + sigma^2) / (2 pi)`` [Hz] and
damping ratio ``zeta = sigma / (2 pi f)``, and with the model's H_b at the
held pose the per-axis ``K_ii = H_b,ii (2 pi f)^2`` and ``D_ii = 2 zeta (2 pi
f) H_b,ii`` (exact for decoupled axes, such as planar translations).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...errors import FlexbaseError
from ...robots.model import Robot
from .log import MeasuredLog

#: Largest joint-angle range [rad] over a free-decay log ("the arm held still").
HELD_RANGE_RAD = 1e-3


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

    from ...dynamics.pinocchio import build_pinocchio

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

