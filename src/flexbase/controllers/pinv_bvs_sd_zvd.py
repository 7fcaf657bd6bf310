"""``pinv-bvs-sd-zvd``: the recommended default: ``pinv-bvs-sd`` on the ZVD-shaped path, every gain from the gain rule.

Two mechanisms that do not compete (they act on different things):

* feedforward: the path's timing is the ZVD shaper of the lowest base mode
  (:mod:`flexbase.controllers.input_shaping`, Singer and Seering 1990), so the
  tip's motion excites it as little as possible; the path itself is
  unchanged, the end point is reached later by the shaper's duration
  2 pi / omega_d,1.  Only the lowest mode: with the gain rule's uniform
  damping ratio the decay rate zeta omega_i is slowest for it, the higher
  modes are damped faster by the feedback, and shaping every mode would
  add their delays too (1.85 s instead of 0.74 s on flex7-line);
* feedback: ``pinv-bvs-sd``'s damped least-squares vibration suppression in
  the null space of J (:func:`flexbase.controllers.pinv_bvs.bounded_vs`,
  H_bm U beta ~ G_b vb, bounded at det J_vs = 0) with self-motion damping,
  which removes what the shaper leaves (nonlinearity, model error,
  the base's response to the quasi-static load).

Gains: G_b, rho and k_s from :mod:`flexbase.controllers.gain_rule` unless the
scenario sets them (G_b adds damping ratio 0.3 to every base mode; k_s =
0.3 omega_1; rho = 0.2).  The tip is tracked by J^+ exactly as ``pinv``
tracks it (J U = 0).
"""

from .._jit import jit
from .base import ControlLaw, gain_index
from .input_shaping import shaped
from .pinv_bvs import bounded_vs
from .pinv_bvs_sd import GAINS_FROM_RULE

#: pinv-bvs-sd's gains, from the gain rule.
GAINS = GAINS_FROM_RULE
RHO, K_S = gain_index(GAINS, "rho"), gain_index(GAINS, "k_s")


@jit
def resolve(inp, p):
    return bounded_vs(inp, p, p.gains[RHO], p.gains[K_S])


CONTROLLER = ControlLaw(
    name="pinv-bvs-sd-zvd",
    description="pinv-bvs-sd on the path ZVD-shaped on the lowest base mode, G_b, rho, k_s from the gain rule: "
                "the recommended default (beyond the paper)",
    resolve=resolve,
    gains=GAINS,
    tracks_exactly=True,
    respects_limits=False,
    reference=shaped("zvd", modes_shaped=1),
    recommended=True,
)
