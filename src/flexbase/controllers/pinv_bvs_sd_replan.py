"""``pinv-bvs-sd-replan``: ``pinv-bvs-sd`` tracking the path on a coupling-warped time.

The controller is ``pinv-bvs-sd``'s; the reference is
:func:`flexbase.controllers.trajectory.warped_reference`: the path's own plan
(any path type) run on a virtual time whose rate drops (to f_min) where the
arm's self-motion is weakly coupled to the base (near det J_vs = 0), the
answer to the paper's closing remark on end-tip speed replanning.  The tip
stays on the geometric path; its timing, and so the time of arrival, changes.
"""

from dataclasses import replace

from . import pinv_bvs_sd
from .trajectory import warped

#: pinv-bvs-sd's law, gains and all, on the warped timing.
CONTROLLER = replace(
    pinv_bvs_sd.CONTROLLER,
    name="pinv-bvs-sd-replan",
    description="pinv-bvs-sd on a replanned tip timing: path rate slowed where det J_vs is near 0 (beyond the paper)",
    reference=warped,
)
