"""``flexbase.Controller``: the control law on its own, for any loop.

The same compiled control step that :func:`flexbase.simulate` applies
(:func:`flexbase.loop.kernels.make_control_step`), with its reference
(planner) state kept between calls, so it can be closed around the user's own
MuJoCo model, another simulator or a real robot's control thread::

    ctrl = flexbase.Controller.from_scenario(flexbase.load_scenario("paper-slow"))
    tau = ctrl.step(t, xi, q, vb, dq)      # measured state at time t -> joint torques (n,) [N m]
    ctrl.reset()

Given the states a simulation logged, ``step`` returns exactly the torques it applied.
"""

from __future__ import annotations

from bisect import bisect_right

import numpy as np

from ..dynamics.loads import carry
from ..errors import FlexbaseError
from ..values import as_float_array
from .kernels import _only, make_call
from .scenario import Scenario
from .setup import setup_run

_FLOAT64 = np.dtype(np.float64)
_CONTIGUOUS = ((8,),) * 4  # the strides of four contiguous float64 vectors


class Controller:
    """A flexbase controller as a stateful object: measured state in, joint torques out.

    Parameters
    ----------
    robot : Robot
        The model the controller believes in.
    name : str
        A controller name (``flexbase list``).
    q0 : array_like, shape (n,)
        Joint angles at the path's start [rad]; the path starts at the tip there.
    displacement : array_like, shape (m,)
        Straight-line tip displacement, inertial frame [m] (pose task: then a rotation vector [rad]).
    duration : float
        Path duration [s] (quintic rest-to-rest), then the end point is held.
    xi0 : array_like, shape (k,), optional
        Base deflection at the start [m or rad] (default: the scenario's rule, rest at equilibrium).
    gains : dict, optional
        The ``[gains]`` table of a scenario: kp, kv, g_b, vs_cutoff or b_b_threshold and the controller's
        own.
    **options
        Further :class:`~flexbase.loop.scenario.Scenario` fields: ``control_rate``,
        ``base_acceleration`` (``model`` or ``measured``), ``torque_limit``.

    Notes
    -----
    ``step`` is compiled (numba) wherever the robot's dynamics are and reuses one
    state buffer; the torques are new arrays.  With ``base_acceleration =
    "measured"`` every call needs ``ab``, the measured base acceleration.  A
    scenario's ``known`` payloads (``[[payload]]``) are in the model from their
    attach time to their release time: ``step`` at time ``t`` uses the model
    that carries those attached at ``t``.
    """

    def __init__(self, robot, name: str = "pinv-vs", *, q0, displacement, duration: float, xi0=None, gains=None,
                 **options):
        from .scenario import _TABLES

        gains = dict(gains or {})
        named = {field: gains.pop(key) for key, field in _TABLES["gains"].items() if key in gains}
        scenario = Scenario(name="controller", robot=robot, controller=name, q0=q0, xi0=xi0, displacement=displacement,
                            duration=duration, controller_gains=gains, **named, **options)
        self._setup(scenario)

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> Controller:
        """The controller ``scenario`` runs, with its robot, path, gains and control rate."""
        self = cls.__new__(cls)
        self._setup(scenario)
        return self

    def _setup(self, scenario: Scenario) -> None:
        robot = scenario.robot
        self.scenario = scenario
        self.k, self.n = robot.k, robot.n
        self.dt = scenario.dt
        run = setup_run(scenario)
        model = run.model
        self._ref_p = run.ref_p
        if not model.compiled:  # Python around Pinocchio: the model parameters pass as they are
            self._call = make_call(run.step, _only, type(run.ctrl_p), False)
            self._model_p = model.params
        else:
            self._call = make_call(run.step, model.with_work, type(run.ctrl_p), True)
            self._model_p = tuple(model.params)[: -model.work_fields]
        self._ctrl_p = tuple(run.ctrl_p)
        stretches = run.stretches  # where the known payloads change (the model carries the first's)
        changes = [s for i, s in enumerate(stretches) if i == 0 or s.controller != stretches[i - 1].controller]
        self._model, self._carried, self._carrying = model, [s.controller for s in changes], 0
        self._switches = [s.start * scenario.dt for s in changes] if len(changes) > 1 else None
        self._measured = run.cfg.measured
        self._cfg = tuple(run.cfg)
        self._no_ab = np.zeros(robot.k)
        self._shapes = ((robot.k,), (robot.n,), (robot.k,), (robot.n,))
        self.reset()

    def reset(self) -> None:
        """Restart the reference at its beginning (t = 0 is the path's start)."""
        self._z = np.array([0.0, 1.0])

    def step(self, t: float, xi, q, vb, dq, ab=None) -> np.ndarray:
        """Joint torques for the measured state at time ``t``.

        Parameters
        ----------
        t : float
            Time since the path's start [s] (the reference is evaluated there).
        xi, vb : array_like, shape (k,)
            Base deflection [m or rad] and velocity [m/s or rad/s].
        q, dq : array_like, shape (n,)
            Joint angles [rad] and velocities [rad/s].
        ab : array_like, shape (k,), optional
            Measured base acceleration [m/s^2 or rad/s^2]; required when the
            scenario's ``base_acceleration`` is ``measured``, unused otherwise.

        Returns
        -------
        ndarray, shape (n,)
            Joint torques [N m], saturated at the torque limit.
        """
        if not (  # four contiguous float64 vectors of the right sizes pass as they are (one test)
            xi.__class__ is q.__class__ is vb.__class__ is dq.__class__ is np.ndarray
            and xi.dtype is q.dtype is vb.dtype is dq.dtype is _FLOAT64
            and (xi.shape, q.shape, vb.shape, dq.shape) == self._shapes
            and (xi.strides, q.strides, vb.strides, dq.strides) == _CONTIGUOUS
        ):
            k, n = self.k, self.n
            xi, q, vb, dq = (as_float_array("xi", xi, k), as_float_array("q", q, n), as_float_array("vb", vb, k),
                             as_float_array("dq", dq, n))
        if self._switches is not None:  # known payloads change: the model carries those attached at t
            i = max(bisect_right(self._switches, t) - 1, 0)
            if i != self._carrying:
                carry(self._model, self._carried[i])
                self._carrying = i
        if self._measured:
            if ab is None:
                raise FlexbaseError("ab: this controller uses the measured base acceleration; pass ab (k values)")
            ab = as_float_array("ab", ab, self.k)
        else:
            ab = self._no_ab
        return self._call(float(t), xi, q, vb, dq, ab, self._z, self._cfg, self._model_p, self._ctrl_p, self._ref_p)
