"""The protocol that every controller follows, and how to add one.

A controller resolves the arm's redundancy: at each sample it returns the
joint acceleration it wants as an affine function of the demanded task
acceleration ``w = v'_e`` (eq. 6: the tip acceleration minus the
velocity-product and base-motion parts),

    ddq = L w + r,

with a compiled function

    resolve(inp: ControlInput, p: ControlParams) -> ControlOutput

(:mod:`flexbase.structs`: ``inp`` holds J, H_bm, H_m, xi, q, vb, dq at the
sample; ``p`` holds G_b, the switching threshold and the controller's own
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

    @njit(cache=True)
    def resolve(inp, p):
        ...                              # read inp.J, inp.H_bm, p.G_b, p.gains[0] (alpha), ...
        return ControlOutput(L, r, det_jvs, b_b, vs_on)

and optionally ``reference``, a factory of the tip reference it tracks
(default :func:`flexbase.controllers.trajectory.line`).
"""

import numpy as np

from ..errors import FlexbaseError
from ..structs import ControlParams


def control_params(module, G_b: np.ndarray, b_b_threshold: float, gains: dict | None = None) -> ControlParams:
    """The parameters passed to ``module.resolve``.

    Parameters
    ----------
    module : module
        The controller module (its ``GAINS`` gives the names, order and defaults of its own gains).
    G_b : ndarray, shape (k, k)
        Vibration-suppression gain [kg/s].
    b_b_threshold : float
        Vibration suppression is off while ``|b_b| = 1/|det J_vs|`` exceeds it [1/(kg m^3)].
    gains : dict, optional
        Values of the controller's own gains by name; missing ones take the module's defaults.

    Raises
    ------
    FlexbaseError
        For a gain the controller does not declare.
    """
    declared = getattr(module, "GAINS", {})
    gains = dict(gains or {})
    unknown = sorted(set(gains) - set(declared))
    if unknown:
        raise FlexbaseError(f"gains.{unknown[0]}: unknown key; allowed: kp, kv, g_b, b_b_threshold"
                            f"{''.join(', ' + g for g in declared)} (the gains of controller {module.NAME!r})")
    values = np.array([float(gains.get(name, default)) for name, default in declared.items()], dtype=float)
    return ControlParams(np.ascontiguousarray(G_b, dtype=float), float(b_b_threshold), values)
