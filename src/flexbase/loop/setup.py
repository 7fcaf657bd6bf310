"""What a run needs before its first sample, made once for :func:`flexbase.simulate` and :class:`flexbase.Controller`.

:func:`setup_run` builds the controller's model, the start state and the
tip there, checks the path against the reach, reads the base modes at the
start (the gain rule and input shaping read them), resolves every gain, runs
the controller's ``prepare`` hook and binds the compiled control step of its
kind (:mod:`flexbase.loop.kernels`).  :class:`RunInfo` is what the result
keeps of it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..controllers import get_controller
from ..controllers.base import ControlLaw
from ..controllers.gain_rule import BaseModes, modes_at_start
from ..controllers.trajectory import Plan, plain
from ..dynamics import Model, model_for
from ..dynamics.loads import carry
from ..errors import FlexbaseError
from ..robots.build import prismatic_mask
from ..robots.model import Robot
from ..structs import ControlParams, LoopConfig
from .events import Stretch, schedule
from .kernels import make_control_step, make_torque_step, task_error_of
from .limits import RunLimits, run_limits
from .paths import PATH_TYPES, path_plan, path_points
from .scenario import Scenario


@dataclass(frozen=True, eq=False)
class RunInfo:
    """The sizes and settings of one run that its result, files and figures need.

    Attributes
    ----------
    robot : str
        The plant robot's name (a preset, or its robot TOML's path).
    k, n, m : int
        Base directions, arm joints, task dimension.
    dt : float
        Control step [s].
    duration, t_total : float
        Path duration and simulated time (path and settle) [s].
    prismatic : ndarray of bool, shape (k,)
        Which base coordinates are translations.
    xi_eq : ndarray, shape (k,)
        The base's static equilibrium at the start [m or rad].
    locked_joints : dict
        URDF joints held fixed: name -> position [m or rad].
    path_type : str
        The path's type (:data:`flexbase.loop.paths.PATH_TYPES`).
    path_start : ndarray, shape (m,)
        The tip at the start [m (, rad)].
    path : dict
        The path type's own keys (``line``: ``displacement``, ``duration``).
    plan : Plan
        The path's own reference (:class:`flexbase.controllers.trajectory.Plan`, unshaped).
    reference_delay : float
        The longest the controller's reference may lag the plan [s]
        (:attr:`flexbase.controllers.trajectory.Reference.delay`).
    G_b : ndarray, shape (k, k)
        The vibration-suppression gain that ran [kg/s] (the scenario's or the gain rule's).
    b_b_threshold : float
        The paper's switching threshold that ran [1/(kg m^3) for paper-3r] (inf: none).
    vs_cutoff : float
        The scale-free switching cutoff that ran (dimensionless; 0: none).
    gains : dict
        The controller's own gains that ran, name -> value (SI; the scenario's, the defaults, the rule's).
    limits : RunLimits
        The joint limits that applied (:class:`flexbase.loop.limits.RunLimits`).
    """

    robot: str
    k: int
    n: int
    m: int
    dt: float
    duration: float
    t_total: float
    prismatic: np.ndarray
    xi_eq: np.ndarray
    locked_joints: dict
    path_type: str
    path_start: np.ndarray
    path: dict
    plan: Plan
    reference_delay: float
    G_b: np.ndarray
    b_b_threshold: float
    vs_cutoff: float
    gains: dict
    limits: RunLimits

    @property
    def settings_gains(self) -> dict:
        """The ``[gains]`` values that ran and a scenario may leave to the rule: ``g_b`` and the controller's own."""
        return {"g_b": self.G_b.tolist(), **self.gains}


@dataclass(frozen=True, eq=False)
class RunContext:
    """What a controller's ``prepare`` hook receives, once per run before the loop
    (:class:`flexbase.controllers.base.ControlLaw`).

    Attributes
    ----------
    scenario : Scenario
        The scenario that runs.
    robot : Robot
        The robot the controller believes in.
    model : Model
        Its dynamics (:func:`flexbase.dynamics.model_for`; ``model.pinocchio`` its Pinocchio model,
        None for the compiled planar chains).
    x0 : ndarray, shape (2 nv,)
        The start state [xi, q, vb, dq].
    p0 : ndarray, shape (m,)
        The tip there [m (, rad)].
    modes : BaseModes
        The base modes at the start (:mod:`flexbase.controllers.gain_rule`).
    ref_fn : callable
        The compiled reference the loop tracks, ``ref_fn(t, z, terms, k, ref_p) -> (p, v, a, z_next)``.
    ref_p : tuple
        Its parameters.
    params : ControlParams
        G_b, the threshold and the controller's own gains in its order.
    gains : dict
        The controller's own gains by name (SI).
    limits : RunLimits
        The joint limits that apply (:class:`flexbase.loop.limits.RunLimits`: position, speed and torque
        limits, inf where none; the loop saturates the torques at ``tau_max``).
    stretches : tuple of Stretch
        The run's stretches of loads (:func:`flexbase.loop.events.schedule`); the model carries the first's.
    plan : Plan
        The path's plan (:class:`flexbase.controllers.trajectory.Plan`).
    reference_delay : float
        How much later than the path's the reference reaches its end [s] (an input shaper's duration; 0 without).
    store : Path or None
        A folder where ``prepare`` may keep what it computed for later runs of the same problem to read back
        (``flexbase benchmark`` and ``flexbase reproduce`` give one; None: nothing is kept).
    """

    scenario: Scenario
    robot: Robot
    model: Model
    x0: np.ndarray
    p0: np.ndarray
    modes: BaseModes
    ref_fn: Any
    ref_p: tuple
    params: ControlParams
    gains: dict
    limits: RunLimits
    stretches: tuple[Stretch, ...]
    plan: Plan
    reference_delay: float
    store: Path | None = None


@dataclass(frozen=True, eq=False)
class RunSetup:
    """A run made ready (:func:`setup_run`).

    Attributes
    ----------
    law : ControlLaw
        The controller.
    model : Model
        The dynamics the controller believes in.
    x0 : ndarray, shape (2 nv,)
        The start state.
    step : callable
        The control step (:func:`flexbase.loop.kernels.make_control_step` or ``make_torque_step``).
    ref_p : tuple
        The reference's parameters.
    ctrl_p : object
        What the controller's compiled function receives (``ControlParams``, or what ``prepare`` made).
    cfg : LoopConfig
        The loop's fixed settings.
    info : RunInfo
    stretches : tuple of Stretch
        When the loads change and what the plant and the controller's model carry
        (:func:`flexbase.loop.events.schedule`; the controller's model carries the first's already).
    """

    law: ControlLaw
    model: Model
    x0: np.ndarray
    step: Any
    ref_p: tuple
    ctrl_p: Any
    cfg: LoopConfig
    info: RunInfo
    stretches: tuple[Stretch, ...]


def check_path(scenario: Scenario, p0: np.ndarray, plan: Plan | None = None) -> None:
    """Raise a one-line error if the start or the path (its ``plan``, default: made from the scenario's path from
    ``p0``) leaves the reachable workspace.

    The reach is :func:`flexbase.robots.reach.reach_of`'s, about the first arm
    joint.  The start tip ``p0`` (the base at the start's deflection xi0, under
    gravity its static equilibrium) must lie within the outer reach about that
    joint with the base undeflected: a static deflection that carries it
    beyond is refused with a message about the mount.  The path (the points of
    plan, :func:`flexbase.loop.paths.path_points`, and first the points the user gave,
    :attr:`flexbase.loop.paths.PathType.waypoints`) is checked about the
    first arm joint where the start's base holds it: every point strictly
    between the inner and outer reach (planar chains) or within the outer reach
    (other robots).
    """
    import pinocchio as pin

    from ..dynamics.pinocchio import build_pinocchio
    from ..robots.reach import reach_of

    robot = scenario.robot
    centre, inner, outer = reach_of(robot)
    pm = build_pinocchio(robot)
    d = min(len(p0), 3)  # the tip's position: the pose task's p0 adds its orientation's rotation vector

    def joint_and_tip(xi):
        """The first arm joint's position and the tip's (d,) [m] with the base at ``xi``, the arm at initial.q."""
        pin.framesForwardKinematics(pm.model, pm.data, np.concatenate([xi, scenario.q0]))
        return pm.data.oMi[pm.arm_root].translation[:d].copy(), pm.data.oMf[pm.tip_id].translation[:d].copy()

    start = float(np.linalg.norm(p0[:d] - centre[:d]))
    if np.any(scenario.xi0 != 0) and not inner < start < outer:
        rest = float(np.linalg.norm(joint_and_tip(np.zeros(robot.k))[1] - centre[:d]))
        if inner < rest < outer:
            field = "initial.xi" if scenario.xi0_given else f"{robot.base_table}.stiffness"
            what = "the given base deflection" if scenario.xi0_given else "the base's static deflection under gravity"
            raise FlexbaseError(
                f"{field}: {what}, xi = {np.round(scenario.xi0, 4).tolist()} m or rad (stiffness "
                f"{np.round(np.diag(robot.K_b), 6).tolist()}), carries the start tip {start:.4f} m from the arm's "
                f"first joint at rest, out of the arm's reach ({inner:.4f} < r < {outer:.4f} m; with the base "
                f"undeflected the tip is {rest:.4f} m from it); allowed: a stiffer mount, or an initial.q whose tip "
                "is nearer the arm's base"
            )
    joint = joint_and_tip(scenario.xi0)[0]
    path = PATH_TYPES[scenario.path_type]
    reach = f"reachable: {inner:.4f} < r < {outer:.4f} m"
    if path.waypoints is not None:
        key, given, _ = path.waypoints(scenario.path_values())
        dist = np.linalg.norm(given - joint[None, : given.shape[1]], axis=1)
        bad = np.flatnonzero((dist >= outer) | (dist <= inner))
        if bad.size:
            raise FlexbaseError(
                f"path.{key}[{bad[0]}]: {np.round(given[bad[0]], 4).tolist()} m is out of the arm's reach (distance "
                f"{dist[bad[0]]:.4f} m from joint 1 at the start; {reach})"
            )
    if plan is None:
        plan = path_plan(scenario.path_type, scenario.path_values(), p0)
    pts = path_points(plan, min(len(p0), 3))
    dist = np.linalg.norm(pts - joint[None, : pts.shape[1]], axis=1)
    bad = np.flatnonzero((dist >= outer) | (dist <= inner))
    if bad.size:
        p = pts[bad[0]]
        raise FlexbaseError(
            f"path.{next(iter(path.keys), 'type')}: the path leaves the reachable workspace at "
            f"{np.round(p, 4).tolist()} m (distance {dist[bad[0]]:.4f} m from joint 1 at the start; {reach})"
        )


def loop_config(scenario: Scenario, robot: Robot, limits: RunLimits, noise: np.ndarray | None = None) -> LoopConfig:
    """The :class:`~flexbase.structs.LoopConfig` of ``scenario`` with the controller believing in ``robot``,
    within ``limits``."""
    return LoopConfig(
        dt=scenario.dt,
        k=robot.k,
        kp=scenario.kp,
        kv=scenario.kv,
        K_b=np.ascontiguousarray(robot.K_b),
        D_b=np.ascontiguousarray(robot.D_b),
        D_m=robot.D_m.copy(),
        tau_max=limits.tau_max,
        q_min=limits.q_min,
        q_max=limits.q_max,
        dq_max=limits.dq_max,
        stop_at_limit=limits.stop,
        qd_max=float(scenario.max_joint_speed),
        measured=scenario.base_acceleration == "measured",
        noise=np.zeros((1, 2 * robot.k)) if noise is None else noise,
        samples=scenario.steps + 1,
        log_stride=scenario.log_stride,
    )


def run_context(scenario: Scenario, controller_robot: Robot | None = None, compiled: bool = True,
                store: str | Path | None = None, reference=None) -> RunContext:
    """What ``scenario``'s controller's ``prepare`` hook receives (:class:`RunContext`; :func:`setup_run` calls it).

    Parameters
    ----------
    scenario : Scenario
    controller_robot : Robot, optional
        The model the controller believes in (default: the scenario's robot); same k, n and task.
    compiled : bool
        Compiled dynamics where they exist (False: Pinocchio and Python).
    store : str or Path, optional
        :attr:`RunContext.store`.
    reference : callable, optional
        A reference factory that replaces the controller's and the path's (:attr:`ControlLaw.reference`'s
        signature), e.g. :func:`flexbase.controllers.trajectory.outside` for a target given at every step.

    Raises
    ------
    FlexbaseError
        For a controller robot of other sizes, or a path that leaves the reach.
    """
    robot = scenario.robot
    ctrl_robot = controller_robot or robot
    if ctrl_robot.k != robot.k or ctrl_robot.n != robot.n or ctrl_robot.task != robot.task:
        raise FlexbaseError("controller_robot: must have the plant robot's k, n and task")
    k, m = robot.k, robot.m
    stretches = schedule(scenario.disturbances, scenario.payloads, k, scenario.dt)
    model = model_for(ctrl_robot, compiled, loads=any(p.known for p in scenario.payloads))
    if stretches[0].controller:
        carry(model, stretches[0].controller)
    x0 = np.concatenate([scenario.xi0, scenario.q0, scenario.vb0, np.zeros(robot.n)])
    if m == 6:  # the pose task's rotation vector is measured from the start orientation
        from ..dynamics.pinocchio import set_orientation_origin

        set_orientation_origin(model.pinocchio, x0)
    p0 = np.asarray(model.terms(x0, model.params).tip, dtype=float)
    values = scenario.path_values()
    plan = path_plan(scenario.path_type, values, p0)

    def plan_for(shaper=None) -> Plan:
        """The path's plan, for the controller's input shaper if it has one (:attr:`PathType.plan`)."""
        return plan if shaper is None else path_plan(scenario.path_type, values, p0, shaper)

    check_path(scenario, p0, plan)
    modes = modes_at_start(model, x0, ctrl_robot.K_b, ctrl_robot.D_b, k)
    law = get_controller(scenario.controller)
    reference = (reference or law.reference or plain)(scenario, p0, modes, plan_for)
    ref_fn, ref_p = reference.fn, reference.params
    params = scenario.control_params(modes)
    gains = dict(zip([g.name for g in law.gains], params.gains.tolist()))
    limits = run_limits(robot, scenario.limits, scenario.torque_limit)
    return RunContext(scenario, ctrl_robot, model, x0, p0, modes, ref_fn, ref_p, params, gains, limits, stretches,
                      plan, reference.delay, None if store is None else Path(store))


def setup_run(scenario: Scenario, controller_robot: Robot | None = None, compiled: bool = True,
              noise: np.ndarray | None = None, store: str | Path | None = None, reference=None) -> RunSetup:
    """Everything ``scenario`` needs before its first sample (module docstring).

    Parameters
    ----------
    scenario : Scenario
    controller_robot : Robot, optional
        The model the controller believes in (default: the scenario's robot); same k, n and task.
    compiled : bool
        Compiled dynamics where they exist (False: Pinocchio and Python).
    noise : ndarray, shape (N, 2 k) or (1, 2 k), optional
        The loop's sensor noise (:class:`~flexbase.structs.LoopConfig`; default none).
    store : str or Path, optional
        Where the controller's ``prepare`` may keep its work (:attr:`RunContext.store`).
    reference : callable, optional
        A reference factory that replaces the controller's and the path's (:func:`run_context`).

    Raises
    ------
    FlexbaseError
        For a controller robot of other sizes, or a path that leaves the reach.
    """
    run = run_context(scenario, controller_robot, compiled, store, reference)
    robot, model, params, m = scenario.robot, run.model, run.params, scenario.robot.m
    law = get_controller(scenario.controller)
    ctrl_p = law.prepare(run) if law.prepare is not None else params
    if law.kind == "acceleration":
        step = make_control_step(model.terms, law.resolve, task_error_of(m), run.ref_fn, model.compiled)
    else:
        step = make_torque_step(model.terms, law.torque, run.ref_fn, model.compiled)
    info = RunInfo(
        robot=robot.name, k=robot.k, n=robot.n, m=m, dt=scenario.dt, duration=scenario.duration,
        t_total=scenario.t_total, prismatic=prismatic_mask(robot), xi_eq=scenario.xi_eq.copy(),
        locked_joints=dict(robot.locked), path_type=scenario.path_type, path_start=run.p0[:m].copy(),
        path=scenario.path_values(), plan=run.plan, reference_delay=run.reference_delay, G_b=params.G_b.copy(),
        b_b_threshold=params.threshold, vs_cutoff=params.cutoff, gains=run.gains, limits=run.limits,
    )
    return RunSetup(law, model, run.x0, step, run.ref_p, ctrl_p, loop_config(scenario, run.robot, run.limits, noise),
                    info, run.stretches)
