"""The protocol that every controller follows, and how to add one.

A controller resolves the arm's redundancy: at each sample it returns the
joint acceleration it wants as an affine function of the demanded task
acceleration ``w = v'_e`` (eq. 6: the tip acceleration minus the
velocity-product and base-motion parts),

    ddq = L w + r,

with a compiled function

    resolve(inp: ControlInput, p: ControlParams) -> ControlOutput

(:mod:`flexbase.structs`: ``inp`` holds J, H_bm, H_m, xi, q, vb, dq at the
sample, and for laws with inequality constraints the estimates w', tau_0 and the torque
limit tau_max; ``p`` holds G_b, the switching threshold and the controller's own
gains; the output holds L (n, m), r (n,), det J_vs, b_b and vs_on).

Because ``w`` contains the base acceleration (``w = a_ref - J'v - J_b ab``),
the affine form lets the simulator solve the algebraic loop between the
controller and the base row of eq. (1) exactly (SPEC section 3), and every
controller ends in the same inverse dynamics, eq. (19):
``tau = H_m ddq + H_bm^T ab + D_m dq + c_m``.

Adding a controller is one module in this package, listed in
``controllers/__init__.py``::

    NAME = "my-law"                      # the name of the CLI and the scenario files
    DESCRIPTION = "one line for flexbase list"
    GAINS = {"alpha": 0.5}               # optional: its own gains and their defaults, set by a scenario's [gains]

    @jit
    def resolve(inp, p):
        ...                              # read inp.J, inp.H_bm, p.G_b, p.gains[0] (alpha), ...
        return ControlOutput(L, r, det_jvs, b_b, vs_on)

and optionally ``reference``, a factory of the tip reference it tracks
(default :func:`flexbase.controllers.trajectory.line`; it receives the base
modes at the start, which input shaping reads), and ``RECOMMENDED = True``
for the one recommended default.  A ``GAINS`` default of None means the gain
rule's value (:mod:`flexbase.controllers.gain_rule`); so does a scenario
without ``g_b`` for G_b.
"""

import numpy as np

from ..errors import FlexbaseError
from ..structs import ControlParams


def check_gains(module, gains: dict | None) -> None:
    """Raise a one-line error for a gain that ``module`` does not declare in its ``GAINS``."""
    declared = getattr(module, "GAINS", {})
    unknown = sorted(set(gains or {}) - set(declared))
    if unknown:
        raise FlexbaseError(f"gains.{unknown[0]}: unknown key; allowed: kp, kv, g_b, b_b_threshold"
                            f"{''.join(', ' + g for g in declared)} (the gains of controller {module.NAME!r})")


def control_params(module, G_b: np.ndarray | None, b_b_threshold: float, gains: dict | None = None,
                   modes=None) -> ControlParams:
    """The parameters passed to ``module.resolve``.

    Parameters
    ----------
    module : module
        The controller module (its ``GAINS`` gives the names, order and defaults of its own gains;
        a default of None means: the value of :func:`flexbase.controllers.gain_rule.rule_gains`).
    G_b : ndarray, shape (k, k), or None
        Vibration-suppression gain [kg/s]; None: :func:`flexbase.controllers.gain_rule.g_b`.
    b_b_threshold : float
        Vibration suppression is off while ``|b_b| = 1/|det J_vs|`` exceeds it [1/(kg m^3)].
    gains : dict, optional
        Values of the controller's own gains by name; missing ones take the module's defaults.
    modes : BaseModes, optional
        The base modes at the start (:func:`flexbase.controllers.gain_rule.modes_at_start`);
        needed when a gain comes from the rule.

    Raises
    ------
    FlexbaseError
        For a gain the controller does not declare.
    """
    from . import gain_rule

    check_gains(module, gains)
    declared = getattr(module, "GAINS", {})
    gains = dict(gains or {})
    needs_rule = G_b is None or any(v is None and name not in gains for name, v in declared.items())
    if needs_rule and modes is None:
        raise ValueError("control_params: a gain comes from the gain rule; pass the base modes")
    rule = gain_rule.rule_gains(modes) if needs_rule else {}
    values = np.array([float(gains.get(name, rule.get(name) if default is None else default))
                       for name, default in declared.items()], dtype=float)
    G_b = gain_rule.g_b(modes) if G_b is None else G_b
    return ControlParams(np.ascontiguousarray(G_b, dtype=float), float(b_b_threshold), values)
