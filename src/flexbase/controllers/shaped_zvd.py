"""``pinv-zvd``: ``pinv`` tracking the path shaped by the ZVD shaper of every base mode (Singer and Seering 1990).

See :mod:`flexbase.controllers.input_shaping` for the equations: the path is
the paper's, its timing is the quintic convolved with the ZVD impulses of
the base's modes (arm held rigid, model at the start), so the end point is
reached later by the shaper's duration.  No gains: the modes come from the model.
"""

from dataclasses import replace

from . import pinv
from .input_shaping import shaped

#: pinv's law (the tip is tracked as pinv tracks it) on the shaped path.
CONTROLLER = replace(
    pinv.CONTROLLER,
    name="pinv-zvd",
    description="pinv on the path input-shaped by ZVD impulses on every base mode (Singer & Seering 1990; path "
                "timing changes)",
    reference=shaped("zvd"),
)
