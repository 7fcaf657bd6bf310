"""flexbase: dynamics and control of kinematically redundant manipulators on flexible bases.

Quick start::

    import flexbase
    result = flexbase.simulate(flexbase.load_scenario("paper-fast"))
    result.summary()["peak_base_deflection_m"]
"""

from . import _jit  # noqa: F401  (first: sets numba's cache folder before any compiled function is defined)
from .controllers import ControlLaw, Gain, register_controller
from .errors import FlexbaseError
from .loop.controller import Controller
from .loop.scenario import Scenario, load_scenario
from .loop.simulate import SimulationResult, simulate
from .results.io import write_run
from .robots.model import PRESETS, PlanarChain, Robot
from .robots.schema import load_robot

__all__ = [
    "ControlLaw",
    "Controller",
    "FlexbaseError",
    "Gain",
    "PRESETS",
    "PlanarChain",
    "Robot",
    "Scenario",
    "SimulationResult",
    "load_robot",
    "load_scenario",
    "register_controller",
    "simulate",
    "write_run",
]
__version__ = "0.1.0"
