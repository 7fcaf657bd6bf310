"""The controller contract: what a controller declares, how it is checked, and how to add one.

A controller is one :class:`ControlLaw` declaration, checked when the
registry loads it (:func:`check_law`: a one-line error naming the module and
the field).  It is one of two kinds.

**kind "acceleration"** (every controller of the package): the controller
resolves the arm's redundancy.  At each sample it returns the joint
acceleration it wants as an affine function of the demanded task
acceleration ``w = v'_e`` (eq. 6: the tip acceleration minus the
velocity-product and base-motion parts),

    ddq = L w + r,

with a compiled function

    resolve(inp: ControlInput, p: ControlParams) -> ControlOutput

(:mod:`flexbase.structs`: ``inp`` holds J, H_bm, H_m, xi, q, vb, dq at the
sample, and for laws with inequality constraints the estimates w', tau_0 and
the torque limit tau_max; ``p`` holds G_b, the switching threshold and the
controller's own gains; the output holds L (n, m), r (n,), det J_vs, b_b and
vs_on).  Because ``w`` contains the base acceleration (``w = a_ref - J'v - J_b
ab``), the affine form lets the simulator solve the algebraic loop between
the controller and the base row of eq. (1) exactly (SPEC section 3), and
every such controller ends in the same inverse dynamics, eq. (19):
``tau = H_m ddq + H_bm^T ab + D_m dq + c_m``.

**kind "torque"**: the controller gives the joint torques itself, from the
time and the measured state,

    torque(inp: TorqueInput, p) -> TorqueOutput

(the loop saturates them at the torque limit and logs det J_vs itself), with
``p`` what its ``prepare`` hook made once before the run (e.g. an optimal
trajectory x*(t), tau*(t) and feedback gains K*(t) for tau = tau*(t) +
K*(t) (x*(t) - x)).  The loop, the logging, the result files and
:class:`flexbase.Controller` are the same for both kinds.

Adding a controller is one module in this package (found by scanning it; no
list to edit), or, outside it, a module that calls
:func:`flexbase.register_controller` or an entry point in the group
``flexbase.controllers`` (:mod:`flexbase.controllers`)::

    from flexbase.controllers.base import ControlLaw, Gain, gain_index

    GAINS = (Gain("alpha", unit="1/s", description="what it does", default=0.5),)
    ALPHA = gain_index(GAINS, "alpha")   # a compile-time index: gains are read by name

    @jit
    def resolve(inp, p):
        ...                              # read inp.J, inp.H_bm, p.G_b, p.gains[ALPHA], ...
        return ControlOutput(L, r, det_jvs, b_b, vs_on)

    CONTROLLER = ControlLaw(
        name="my-law", description="one line for flexbase list", resolve=resolve, gains=GAINS,
        tracks_exactly=True,             # J ddq = w for every w (J L = I, J r = 0): the tests check it
        respects_limits=False,           # keeps the joint limits by construction (flexbase list --json)
    )

A gain comes either with a ``default`` or from the gain rule (``rule=True``,
:mod:`flexbase.controllers.gain_rule`, which sets ``rho`` and ``k_s``); a
scenario's ``[gains]`` table sets any of them by name.  ``G_b`` and the
switching rules are every controller's (``[gains] g_b``; ``vs_cutoff``, scale-free, and the paper's
``b_b_threshold``); G_b comes from the rule when a scenario sets none.

This module imports nothing of the package at its top: it is in the cache
key of every compiled controller (:func:`flexbase._cache.dependencies`), the
registry's checks and the gains' resolution are in :mod:`flexbase.controllers`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

#: The kinds of controller (module docstring).
KINDS = ("acceleration", "torque")
#: Gains every scenario sets for every controller (``[gains]``); a controller's own gain may not be called so.
SCENARIO_GAINS = ("kp", "kv", "g_b", "b_b_threshold", "vs_cutoff")
#: Default ``[gains] vs_cutoff`` (dimensionless): vibration suppression acts in the base directions whose normalised
#: coupling to the self-motion is at least this (where a scenario gives no ``b_b_threshold``).  The smallest value
#: of those tried (1e-3 to 0.1) with which pinv-vs completes every shipped scenario, a UR5 and a Kinova arm on
#: 3-axis mounts (docs/beyond-the-paper.md "The scale-free switch"; at 0.02 it diverges on panda-mount-line).
VS_CUTOFF = 0.05


@dataclass(frozen=True)
class Gain:
    """One gain of a controller's own.

    Attributes
    ----------
    name : str
        Its key in a scenario's ``[gains]`` table (lower case, digits, ``_``).
    unit : str
        Its SI unit (``"-"`` for a dimensionless one).
    description : str
        What it sets, one line.
    default : float, optional
        Its value when the scenario sets none; exactly one of ``default`` and ``rule``.
    rule : bool
        Its value comes from the gain rule (:func:`flexbase.controllers.gain_rule.rule_gains`, by name).
    """

    name: str
    unit: str
    description: str
    default: float | None = None
    rule: bool = False


@dataclass(frozen=True)
class ControlLaw:
    """The declaration of one controller (module docstring).

    Attributes
    ----------
    name : str
        The name of the CLI and the scenario files (lower case, digits, ``-``).
    description : str
        One line for ``flexbase list``.
    tracks_exactly : bool
        Whether the commanded task acceleration is realised exactly wherever the law is defined:
        kind "acceleration": J L = I and J r = 0 (the tests check it for every such controller).
    respects_limits : bool
        Whether the law keeps the joint limits by construction (``flexbase list --json``; SPEC
        section 8), not only through the loop's saturation.
    kind : str
        ``"acceleration"`` (``resolve``) or ``"torque"`` (``torque``); :data:`KINDS`.
    resolve : callable
        Kind "acceleration": compiled ``resolve(inp: ControlInput, p) -> ControlOutput``.
    torque : callable
        Kind "torque": compiled ``torque(inp: TorqueInput, p) -> TorqueOutput``.
    gains : tuple of Gain
        The controller's own gains, in the order of ``ControlParams.gains`` (read them through
        :func:`gain_index`).
    prepare : callable, optional
        ``prepare(run: RunContext) -> p`` (:class:`flexbase.loop.setup.RunContext`), called once per
        run before the loop: what ``resolve`` or ``torque`` receives as ``p``.  Default: the
        :class:`~flexbase.structs.ControlParams` of the run's gains.
    reference : callable, optional
        A factory of the tip reference the controller tracks instead of the path's own plan:
        ``reference(scenario, p0, modes, plan) -> Reference`` (:class:`flexbase.controllers.trajectory.Reference`:
        the compiled reference, its parameters and its delay), with ``plan(shaper=None)`` the path's
        :class:`~flexbase.controllers.trajectory.Plan` (for any path type, :mod:`flexbase.loop.paths`; given an
        input shaper's impulses, planned for them) and ``modes`` the base modes at the start, which input shaping
        reads (:mod:`flexbase.controllers.input_shaping`, :func:`flexbase.controllers.trajectory.warped`).
    report : callable, optional
        ``report(p) -> dict``, called once after the run with what ``prepare`` made: summary.json keys
        the controller reports (each declared in :data:`flexbase.loop.metrics.SUMMARY_KEYS` as
        ``reported``, e.g. ``ocp``: an optimal controller's solves) -> their values.
    reset : callable, optional
        ``reset(p) -> None``: restarts the state a law keeps in ``p`` between samples (a held torque, a
        receding horizon's solution), in place; :meth:`flexbase.Controller.reset` calls it.
    recommended : bool
        The one recommended default (``flexbase list``; exactly one controller says so).
    switches_vs : bool
        Its vibration-suppression term switches off near algorithmic singularities (``vs_on``): the run's
        summary warns when it never switched on or was off for most of the run.
    """

    name: str
    description: str
    tracks_exactly: bool
    respects_limits: bool
    kind: str = "acceleration"
    resolve: Callable | None = None
    torque: Callable | None = None
    gains: tuple[Gain, ...] = ()
    prepare: Callable | None = None
    reference: Callable | None = None
    report: Callable | None = None
    reset: Callable | None = None
    recommended: bool = False
    switches_vs: bool = False

    @property
    def compiled_function(self) -> Callable:
        """The compiled function of its kind (``resolve`` or ``torque``)."""
        return self.resolve if self.kind == "acceleration" else self.torque


def gain_index(gains, name: str) -> int:
    """The index of the gain ``name`` in ``gains`` (a tuple of :class:`Gain`): ``p.gains[index]`` in a resolve.

    A module-level constant, so numba compiles it in; an unknown name is an error when the module loads.
    """
    names = [g.name for g in gains]
    if name not in names:
        from ..errors import FlexbaseError  # here: this module stays out of the compiled controllers' cache keys

        raise FlexbaseError(f"gains: no gain {name!r} is declared; declared: {', '.join(names) or 'none'}")
    return names.index(name)
