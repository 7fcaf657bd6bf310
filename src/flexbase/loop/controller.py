"""``flexbase.Controller``: the control law on its own, for any loop.

The same compiled control step that :func:`flexbase.simulate` applies
(:func:`flexbase.loop.kernels.make_control_step`), with its reference
(planner) state kept between calls, so it can be closed around the user's own
MuJoCo model, another simulator or a real robot's control thread::

    ctrl = flexbase.Controller.from_scenario(flexbase.load_scenario("paper-slow"))
    tau = ctrl.step(t, xi, q, vb, dq)      # measured state at time t -> joint torques (n,) [N m]
    ctrl.reset()

Given the states a simulation logged, ``step`` returns exactly the torques it applied.

A reference from outside (a planner, an operator's hand): ``step(..., target=(p, v, a))`` tracks that desired
tip for the step instead of the path, and a controller built without a path
(``flexbase.Controller(robot, name, q0=...)``) takes a target at every step.  The target replaces the
controller's whole reference: an input-shaped controller (``pinv-bvs-sd-zvd``, the recommended one; ``pinv-zv``,
``pinv-zvd``) cannot shape a reference it receives one sample at a time, so it tracks the target with its
feedback law as it is (``pinv-bvs-sd``'s: tip tracking, bounded vibration suppression, self-motion damping);
``pinv-bvs-sd-replan`` tracks it without its warped timing.  Shape or smooth the target upstream where needed.
"""

from __future__ import annotations

from bisect import bisect_right

import numpy as np

from ..controllers.trajectory import outside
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
        Joint angles at the start [rad]; the path starts at the tip there.
    displacement : array_like, shape (m,), optional
        Straight-line tip displacement, inertial frame [m] (pose task: then a rotation vector [rad]).
    duration : float, optional
        Path duration [s] (quintic rest-to-rest), then the end point is held.  Without ``displacement`` and
        ``duration`` the controller has no path and every :meth:`step` needs a ``target``.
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
    state buffer; a target's arrays are read where they are; the torques are new arrays.  With ``base_acceleration =
    "measured"`` every call needs ``ab``, the measured base acceleration.  A scenario's ``known`` payloads
    (``[[payload]]``) are in the model from their attach time to their release time: ``step`` at time ``t`` uses
    the model that carries those attached at ``t``.  The first step with a target compiles
    (or loads from the cache) the control step around :func:`flexbase.controllers.trajectory.target_reference`.
    """

    def __init__(self, robot, name: str = "pinv-vs", *, q0, displacement=None, duration: float | None = None,
                 xi0=None, gains=None, **options):
        from .scenario import _TABLES

        if (displacement is None) != (duration is None):
            missing = "duration" if duration is None else "displacement"
            raise FlexbaseError(f"{missing}: a path needs both displacement and duration; allowed: both, or neither "
                                "(no path: every step takes a target)")
        gains = dict(gains or {})
        named = {field: gains.pop(key) for key, field in _TABLES["gains"].items() if key in gains}
        path = ({"displacement": displacement, "duration": duration} if displacement is not None
                else {"path_type": "hold", "duration": 1.0})  # no path: the start held, never tracked
        scenario = Scenario(name="controller", robot=robot, controller=name, q0=q0, xi0=xi0, controller_gains=gains,
                            **path, **named, **options)
        self._setup(scenario, has_path=displacement is not None)

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> Controller:
        """The controller ``scenario`` runs, with its robot, path, gains and control rate."""
        self = cls.__new__(cls)
        self._setup(scenario, has_path=True)
        return self

    def _setup(self, scenario: Scenario, has_path: bool) -> None:
        robot = scenario.robot
        self.scenario = scenario
        self.k, self.n, self.m = robot.k, robot.n, robot.m
        self.dt = scenario.dt
        run = setup_run(scenario) if has_path else setup_run(scenario, reference=outside)
        self._path = self._bind(run) if has_path else None
        self._target = None if has_path else self._bind(run)  # with a path: made on the first step with a target
        self._law, self._prepared = run.law, [run.ctrl_p]  # what the law's reset restarts, per bound call
        stretches = run.stretches  # where the known payloads change (the model carries the first's)
        changes = [s for i, s in enumerate(stretches) if i == 0 or s.controller != stretches[i - 1].controller]
        self._carried, self._carrying = [s.controller for s in changes], 0
        self._switches = [s.start * scenario.dt for s in changes] if len(changes) > 1 else None
        self._no_ab = np.zeros(robot.k)
        self._shapes = ((robot.k,), (robot.n,), (robot.k,), (robot.n,))
        self._task_shape = (robot.m,)
        self.reset()

    @staticmethod
    def _bind(run):
        """The compiled call of a run's control step, its fixed arguments (model, controller, reference) and its
        model (which :func:`flexbase.dynamics.loads.carry` changes where known payloads do)."""
        model = run.model
        if not model.compiled:  # Python around Pinocchio: the model parameters pass as they are
            call, model_p = make_call(run.step, _only, type(run.ctrl_p), False), model.params
        else:
            call, model_p = make_call(run.step, model.with_work, type(run.ctrl_p), True), \
                tuple(model.params)[: -model.work_fields]
        return call, tuple(run.cfg), model_p, tuple(run.ctrl_p), run.ref_p, run.cfg.measured, model

    def reset(self) -> None:
        """Restart the reference at its beginning (t = 0 is the path's start), and the state the controller keeps
        between samples (:attr:`flexbase.controllers.base.ControlLaw.reset`: a held torque, a receding horizon)."""
        self._z = np.array([0.0, 1.0])
        if self._law.reset is not None:
            for prepared in self._prepared:
                self._law.reset(prepared)

    def step(self, t: float, xi, q, vb, dq, ab=None, target=None) -> np.ndarray:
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
        target : tuple of 3 array_like, shape (m,) each, optional
            ``(p, v, a)``: the desired tip position [m], velocity [m/s] and acceleration [m/s^2] at ``t``,
            tracked instead of the path for this step (pose task: the last three of each are the rotation vector
            of the orientation relative to the start [rad], the world-frame angular velocity [rad/s] and its
            rate [rad/s^2]).  Required when the controller has no path.  A tuple of three contiguous float64
            arrays of m values passes as it is (like the state: no copy, no check); anything else is checked
            (finite, m values each) and converted.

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
        if target is None:
            if self._path is None:
                raise FlexbaseError(f"target: this controller was built without a path; pass target = (p, v, a), "
                                    f"{self.m} values each, at every step")
            call, cfg, model_p, ctrl_p, ref_p, measured, _ = self._path
        else:
            if self._target is None:
                run = setup_run(self.scenario, reference=outside)
                self._target = self._bind(run)
                self._prepared.append(run.ctrl_p)
                if self._carrying:
                    carry(self._target[-1], self._carried[self._carrying])
            call, cfg, model_p, ctrl_p, _, measured, _ = self._target
            ref_p = self._checked_target(target)
        if self._switches is not None:  # known payloads change: the models carry those attached at t
            i = max(bisect_right(self._switches, t) - 1, 0)
            if i != self._carrying:
                for bound in (self._path, self._target):
                    if bound is not None:
                        carry(bound[-1], self._carried[i])
                self._carrying = i
        if measured:
            if ab is None:
                raise FlexbaseError("ab: this controller uses the measured base acceleration; pass ab (k values)")
            ab = as_float_array("ab", ab, self.k)
        else:
            ab = self._no_ab
        return call(float(t), xi, q, vb, dq, ab, self._z, cfg, model_p, ctrl_p, ref_p)

    def _checked_target(self, target) -> tuple:
        """``target`` = (p, v, a) as three float64 arrays (m,): passed as they are when they are such (like the
        measured state, one test), else checked (finite, m values each)."""
        if target.__class__ is tuple and len(target) == 3:
            p, v, a = target
            if (p.__class__ is v.__class__ is a.__class__ is np.ndarray and p.dtype is v.dtype is a.dtype is _FLOAT64
                    and p.shape == v.shape == a.shape == self._task_shape and p.strides == v.strides == a.strides
                    == _CONTIGUOUS[0]):
                return target
        if not (isinstance(target, (tuple, list)) and len(target) == 3):
            raise FlexbaseError(f"target: must be (p, v, a), three arrays of {self.m} values each [m, m/s, m/s^2], "
                                f"got {type(target).__name__}")
        return tuple(as_float_array(f"target.{name}", row, self.m) for name, row in zip("pva", target))
