"""``pinv-bvs-sd``: ``pinv-bvs`` with the arm's self-motion damped.

The momentum that vibration suppression takes from the base stays in the
arm's self-motion; with ``pinv-vs`` it is removed only by the joint damping
D_m, so after the path ends the arm keeps drifting along its self-motion
(and may cross the algorithmic singularity again).  Here the prior of the
damped least squares of :func:`flexbase.controllers.pinv_bvs.bounded_vs` is
the self-motion damping beta_0 = -k_s U^T dq: the null-space acceleration
meets the vibration-suppression constraint where the self-motion is well
coupled to the base and damps the self-motion velocity (rate k_s, the gain `k_s`) where it
is not.  Since both act on the same n - m self-motion directions they trade
off through lambda: the damping costs vibration suppression in proportion
lambda^2 / (|H_n|^2 + lambda^2).
"""


from dataclasses import replace

from .._jit import jit
from .base import ControlLaw, Gain, gain_index
from .pinv_bvs import GAINS as BVS_GAINS
from .pinv_bvs import bounded_vs

#: pinv-bvs's rho, and k_s, the self-motion damping rate (chosen by the rule in README "Beyond the paper").
GAINS = (*BVS_GAINS, Gain("k_s", "1/s", "self-motion damping rate", default=3.0))
RHO, K_S = gain_index(GAINS, "rho"), gain_index(GAINS, "k_s")
#: The same gains left to the gain rule (the laws built on this one that take them from it).
GAINS_FROM_RULE = tuple(replace(g, default=None, rule=True) for g in GAINS)


@jit
def resolve(inp, p):
    return bounded_vs(inp, p, p.gains[RHO], p.gains[K_S])


CONTROLLER = ControlLaw(
    name="pinv-bvs-sd",
    description="pinv-bvs + self-motion damping as the least-squares prior (beyond the paper)",
    resolve=resolve,
    gains=GAINS,
    tracks_exactly=True,
    respects_limits=False,
)
