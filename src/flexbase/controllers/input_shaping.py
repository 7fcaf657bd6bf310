"""Input shaping of the path: the tip's reference convolved with impulses that cancel the base's modes.

N. C. Singer, W. P. Seering, "Preshaping command inputs to reduce system
vibration", ASME J. Dynamic Systems, Measurement, and Control
112(1):76-82, 1990 (the ZV and ZVD shapers; the industrial baseline).
For one mode of natural frequency omega and damping ratio zeta, with
omega_d = omega sqrt(1 - zeta^2), Delta = pi / omega_d and
K = exp(-zeta pi / sqrt(1 - zeta^2)), the impulses (time, amplitude) are

    ZV : (0, 1/(1+K)), (Delta, K/(1+K))
    ZVD: (0, 1/(1+K)^2), (Delta, 2K/(1+K)^2), (2 Delta, K^2/(1+K)^2)

whose sum sum_j A_j exp(zeta omega t_j) exp(i omega_d t_j) vanishes (ZV), and
so does its derivative in omega (ZVD: robust to frequency error).  A linear
mode driven by the shaped command therefore has no vibration left after the
last impulse.  For k modes the shapers of every mode are convolved (all
sums of times, products of amplitudes; 2^k or 3^k impulses).  The modes are
those of the controller's model at the start with the arm held rigid
(:func:`flexbase.controllers.gain_rule.base_modes`: K_b phi = omega^2 H_b phi,
H_b the base block of M(q0, xi0); zeta the passive modal damping from D_b).

The shaped reference is sum_j A_j r(t - t_j) for the paper's quintic line
r: the tip stays on the same straight line (the amplitudes are positive and
sum to 1), its timing changes, and the end point is reached at T + sum of
the shapers' durations.  The tip is tracked with ``pinv`` (no feedback of
the base: this is a feedforward method).
"""

from __future__ import annotations

import itertools

import numpy as np

from .._jit import jit
from .trajectory import quintic

#: Shaper kinds: name -> the impulse amplitudes' polynomial in K (coefficients of K^j).
SHAPERS = {"zv": (1.0, 1.0), "zvd": (1.0, 2.0, 1.0)}


def impulses(kind: str, omega, zeta) -> tuple[np.ndarray, np.ndarray]:
    """Times [s] (J,) and amplitudes (J,) of the ``kind`` shaper of the modes ``omega`` [rad/s], ``zeta`` [-].

    The shapers of the modes are convolved.

    Sorted by time; the amplitudes are positive and sum to 1.
    """
    coeffs = np.array(SHAPERS[kind])
    per_mode = []
    for w, z in zip(np.atleast_1d(omega), np.atleast_1d(zeta)):
        z = float(np.clip(z, 0.0, 0.99))
        K = np.exp(-z * np.pi / np.sqrt(1.0 - z * z))
        delta = np.pi / (w * np.sqrt(1.0 - z * z))
        amps = coeffs * K ** np.arange(len(coeffs))
        per_mode.append([(j * delta, a / amps.sum()) for j, a in enumerate(amps)])
    combos = [(sum(t for t, _ in c), float(np.prod([a for _, a in c]))) for c in itertools.product(*per_mode)]
    combos.sort()
    return np.array([t for t, _ in combos]), np.array([a for _, a in combos])


@jit
def shaped_line_reference(t, z, terms, k, params):
    """The quintic straight line convolved with impulses: sum_j A_j (p, v, a)(t - t_j).

    Same signature as :func:`flexbase.controllers.trajectory.line_reference`;
    ``params = (p0 (m,), displacement (m,), T [s], times (J,) [s], amplitudes (J,))``.
    """
    p0, d, T, times, amps = params
    s = 0.0
    ds = 0.0
    dds = 0.0
    for j in range(times.shape[0]):
        sig, d1, d2 = quintic((t - times[j]) / T)
        s += amps[j] * sig
        ds += amps[j] * d1
        dds += amps[j] * d2
    return p0 + s * d, (ds / T) * d, (dds / (T * T)) * d, z


def shaped_line(kind: str, modes_shaped: int | None = None):
    """The reference factory ``reference(scenario, p0, modes)`` of the ``kind`` shaper on the start's modes, for the
    scenario's line.

    ``modes_shaped``: shape only the that many lowest modes (None: every mode).
    """

    def reference(scenario, p0, modes):
        times, amps = impulses(kind, modes.omega[:modes_shaped], modes.zeta0[:modes_shaped])
        return shaped_line_reference, (
            np.asarray(p0, dtype=float).copy(),
            np.asarray(scenario.displacement, dtype=float).copy(),
            float(scenario.duration),
            times,
            amps,
        )

    return reference
