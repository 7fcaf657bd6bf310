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

The shaped reference is sum_j A_j r(t - t_j) for the whole reference r of
the path (its :class:`~flexbase.controllers.trajectory.Plan`, every path
type; :func:`flexbase.controllers.trajectory.path_reference`), never one
segment at a time: a linear mode driven by it keeps no vibration after the
last impulse, whatever the path.  The amplitudes are positive and sum to 1,
so a straight line stays on its line (its timing changes), a hold stays a
hold, and the end point is reached later by the shaper's duration t_J.  A
curved path is smoothed: the shaped reference cuts inside a circle's arc by
about its radius times the spread of its angle over the impulses.  A
``waypoints`` path is planned for its shaper (``plan(shaper)``,
:mod:`flexbase.loop.paths`): the values its spline passes are solved so that
the *shaped* reference passes every waypoint, at its time plus the shaper's
mean delay sum_j A_j t_j, and comes to rest at the last one t_J after its
time.  The tip is tracked as the controller tracks any reference (``pinv``
has no feedback of the base: a feedforward method).
"""

from __future__ import annotations

import itertools

import numpy as np

from .trajectory import Reference, path_reference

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


def shaped(kind: str, modes_shaped: int | None = None):
    """The reference factory ``reference(scenario, p0, modes, plan)`` of the ``kind`` shaper on the start's modes,
    for any path: its plan for the shaper (``plan(shaper)``), convolved with the impulses.

    ``modes_shaped``: shape only the that many lowest modes (None: every mode).
    """

    def reference(scenario, p0, modes, plan):
        times, amps = impulses(kind, modes.omega[:modes_shaped], modes.zeta0[:modes_shaped])
        made = plan((times, amps))
        return Reference(path_reference, (made.breaks, made.coeffs, times, amps), float(times[-1]))

    return reference
