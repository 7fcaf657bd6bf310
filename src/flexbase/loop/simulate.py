"""The closed loop: sampled control with a zero-order hold on the torque, and its result.

At every control sample ``t_i = i dt`` the controller reads the plant's
state, computes the reference tip acceleration (eq. 17), resolves the
redundancy (``ddq = L w + r``, see :mod:`flexbase.controllers.base`; a
controller of the torque kind gives the torques itself instead),
obtains the base acceleration (model-predicted: the algebraic loop between
the controller and the base row of eq. (1) solved exactly; or measured: the
last sample's plant value plus noise), and applies the inverse dynamics of
eq. (19).  The plant then integrates eq. (1) over one step with that torque
held.  The robot's dynamics are compiled (:func:`flexbase.dynamics.model_for`),
so on the default plant the whole loop runs in machine code; on MuJoCo a
Python loop calls the compiled control step; with ``compiled=False`` the same
bodies run as Python around Pinocchio (the reference the tests compare with).
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from .._cache import CompileClock
from ..dynamics.loads import carry
from ..plants import make_plant
from ..structs import LoopState
from .kernels import make_loop
from .limits import first_violation
from .log import SIGNALS, allocate_log, log_columns
from .scenario import Scenario
from .setup import RunInfo, setup_run

STATUS = {0: "ok", 1: "diverged", 2: "diverged", 3: "diverged", 4: "limit"}
REASON = {1: "non-finite state", 2: "joint speed above the bound", 3: "non-finite torque from the controller",
          4: "stopped at a joint limit"}


@dataclass(eq=False)
class SimulationResult:
    """One closed-loop run.  Arrays are time-first: shape (N,) or (N, width).

    Every signal of :data:`flexbase.loop.log.SIGNALS` is a read-only
    attribute of the same name (``r.t``, ``r.xi``, ``r.q``, ``r.tau``,
    ``r.det_jvs``, ``r.tip_err``, ...; each documented with its unit).

    Attributes
    ----------
    scenario, controller, plant : str
        Names as given.
    signals : dict of str to ndarray
        The signals by name (what the attributes read).
    status : str
        ``ok``, ``diverged``, ``limit`` (stopped at a joint limit, ``[limits] on_violation = "stop"``) or
        ``interrupted``; ``message`` says why.
    message : str
    wall_time_s : float
        Seconds spent in the simulation loop, compiling left out.
    compile_time_s : float
        Seconds numba spent compiling during the run (0 when every compiled function came from the cache).
    info : RunInfo
        The run's sizes and the settings that ran (:class:`flexbase.loop.setup.RunInfo`: the path, the gains).
    report : dict
        What the controller reported of its run (:attr:`flexbase.controllers.base.ControlLaw.report`: summary.json
        keys -> values; empty for most controllers).
    """

    scenario: str
    controller: str
    plant: str
    signals: dict
    status: str
    message: str
    wall_time_s: float
    compile_time_s: float
    info: RunInfo
    report: dict = field(default_factory=dict)

    @property
    def completed(self) -> bool:
        """True when the whole simulated time ran without divergence."""
        return self.status == "ok"

    def columns(self) -> dict[str, np.ndarray]:
        """The columns of ``timeseries.csv``, name -> (N,) array (:func:`flexbase.loop.log.log_columns`)."""
        info = self.info
        return {col: self.signals[name] if j is None else self.signals[name][:, j]
                for col, name, j in log_columns(info.k, info.n, info.m)}

    def to_pandas(self):
        """The time series as a :class:`pandas.DataFrame` with the CSV's columns."""
        import pandas as pd

        return pd.DataFrame(self.columns())

    def summary(self) -> dict:
        """The metrics of ``summary.json`` (SPEC section 5)."""
        from .metrics import summarize

        return summarize(self)


def _signal(s):
    width = "" if s.width is None else f", {s.width}"
    return property(lambda self: self.signals[s.name], doc=f"ndarray, shape (N{width}): {s.description} [{s.unit}].")


for _s in SIGNALS:
    setattr(SimulationResult, _s.name, _signal(_s))


def _noise(scenario: Scenario, N: int, k: int) -> np.ndarray:
    """Seeded sensor noise (N, 2 k): base acceleration, then base velocity; one zero row (1, 2 k) without noise."""
    rng = np.random.default_rng(scenario.seed)
    if scenario.accel_noise == 0 and scenario.velocity_noise == 0:
        return np.zeros((1, 2 * k))
    noise = np.zeros((N, 2 * k))
    if scenario.accel_noise > 0:
        noise[:, :k] = rng.normal(0.0, scenario.accel_noise, (N, k))
    if scenario.velocity_noise > 0:
        noise[:, k:] = rng.normal(0.0, scenario.velocity_noise, (N, k))
    return noise


class _Interrupt:
    """Within ``with _Interrupt() as flag``: Ctrl-C (SIGINT) sets ``flag.raised`` instead of raising (main thread
    only)."""

    def __enter__(self):
        self.raised = False
        self._old = None
        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum, frame):
        self.raised = True

    def __exit__(self, *exc):
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
        return False


def simulate(
    scenario: Scenario, *, controller_robot=None, compiled: bool = True, progress=None, max_memory: float | None = None,
    store=None,
) -> SimulationResult:
    """Run ``scenario`` in closed loop.

    Parameters
    ----------
    scenario : Scenario
    controller_robot : Robot, optional
        The model the controller believes in (defaults to the plant's robot;
        differ them to study model error).
    compiled : bool
        Use the compiled dynamics where they exist (False: Pinocchio and Python everywhere).
    progress : callable, optional
        Called as ``progress(t_done, t_total)`` after every simulated second.
    max_memory : float, optional
        Memory budget of the run [bytes], checked before anything is
        allocated (:meth:`Scenario.check_memory`; default a share of the RAM).
    store : str or Path, optional
        A folder where the controller's ``prepare`` may keep its work for later runs of the same problem
        (:attr:`flexbase.loop.setup.RunContext.store`: ``optimal`` keeps its solutions there).

    Returns
    -------
    SimulationResult
        Also when the run diverged (``status == "diverged"``) or was
        interrupted by Ctrl-C (``status == "interrupted"``): what was simulated.

    Examples
    --------
    A short run: the tip of ``paper-3r`` 0.1 m in -x in 0.5 s, no settling time; one row per
    control sample (1 kHz) and the tip at the end of the line, 0.1 m from where it started.

    >>> scenario = flexbase.load_scenario("paper-fast").replace(displacement=[-0.1, 0.0], duration=0.5, settle=0.0)
    >>> result = flexbase.simulate(scenario)
    >>> result.completed, result.t.shape, result.xi.shape, result.q.shape
    (True, (501,), (501, 1), (501, 3))
    >>> bool(abs(result.tip[-1, 0] - result.tip[0, 0] + 0.1) < 1e-5)
    True
    """
    scenario.check_memory(max_memory)
    with CompileClock() as clock:  # numba compiling in first calls: kept apart from the loop time
        return _simulate(scenario, controller_robot, compiled, progress, clock, store)


def _simulate(scenario: Scenario, controller_robot, compiled: bool, progress, clock: CompileClock,
              store) -> SimulationResult:
    """:func:`simulate` after its memory check; ``clock`` counts the compile time."""
    robot = scenario.robot
    k, n, m = robot.k, robot.n, robot.m
    N = scenario.steps + 1
    run = setup_run(scenario, controller_robot, compiled, _noise(scenario, N, k), store)
    dt = scenario.dt
    loaded = bool(scenario.disturbances or scenario.payloads)
    stretches = run.stretches
    plant = make_plant(scenario.plant, robot, dt, scenario.substeps, compiled,
                       max(len(s.plant.payloads) for s in stretches) if loaded else None)
    log = allocate_log(scenario.log_rows, k, n, m)
    loop = make_loop(run.step, plant.step, run.model.compiled and plant.compiled)
    state = LoopState(run.x0.copy(), np.zeros(k), np.array([0.0, 1.0]))  # reference state: virtual time [s], rate
    chunk = max(1, int(round(scenario.control_rate)))
    done, status, stretch = 0, 0, 0
    wall = 0.0
    with _Interrupt() as interrupt:
        while done < N and status == 0 and not interrupt.raised:
            if stretch < len(stretches) and stretches[stretch].start == done:  # the loads change here
                if loaded:
                    plant.set_loads(stretches[stretch].plant)
                if stretch and stretches[stretch].controller != stretches[stretch - 1].controller:
                    carry(run.model, stretches[stretch].controller)
                stretch += 1
            end = min(N, done + chunk, stretches[stretch].start if stretch < len(stretches) else N)
            start, compiling = time.perf_counter(), clock.seconds
            done, status, state = loop(
                done, end, state, run.cfg, run.model.params, plant.params, run.ctrl_p, run.ref_p, log
            )
            wall += time.perf_counter() - start - (clock.seconds - compiling)
            if progress is not None:
                progress(min(max(done - 1, 0) * dt, scenario.t_total), scenario.t_total)  # time of the last sample done
    report = _report(run.law, run.ctrl_p)
    rows = -(-done // scenario.log_stride)  # the logged samples among the first ``done``
    signals = {name: arr[:rows] for name, arr in log._asdict().items()}
    signals["tip_err"] = np.linalg.norm(signals["tip_des"][:, : min(m, 3)] - signals["tip"][:, : min(m, 3)], axis=1)
    t_last = max(done - 1, 0) * dt
    if interrupt.raised and status == 0 and done < N:
        name, message = "interrupted", f"interrupted by the user after t = {t_last:.4f} s"
    elif status == 4:  # the state returned is the sample's that is outside the limits
        x = state.x
        name = STATUS[4]
        message = (f"{REASON[4]} at t = {t_last:.4f} s: "
                   f"{first_violation(run.info.limits, x[k : k + n], x[2 * k + n :])}")
    else:
        name, message = STATUS[status], ("" if status == 0 else f"{REASON[status]} after t = {t_last:.4f} s")
    return SimulationResult(
        scenario=scenario.name,
        controller=scenario.controller,
        plant=scenario.plant,
        signals=signals,
        status=name,
        message=message,
        wall_time_s=wall,
        compile_time_s=clock.seconds,
        info=run.info,
        report=report,
    )


def _report(law, ctrl_p) -> dict:
    """``law``'s report of its run (:attr:`~flexbase.controllers.base.ControlLaw.report`), its keys checked: each a
    summary.json key declared ``reported`` (:data:`flexbase.loop.metrics.SUMMARY_KEYS`)."""
    from ..errors import FlexbaseError
    from .metrics import REPORTED_KEYS

    report = {} if law.report is None else law.report(ctrl_p)
    unknown = sorted(set(report) - set(REPORTED_KEYS)) if isinstance(report, dict) else None
    if unknown is None or unknown:
        raise FlexbaseError(f"controller {law.name}: report: must give summary.json keys declared as reported, got "
                            f"{unknown[0] if unknown else type(report).__name__!r}; allowed: "
                            f"{', '.join(REPORTED_KEYS)}")
    return report


def print_progress(label: str, stream=None):
    """A progress callback writing ``label: t / T s simulated`` to ``stream`` (default stderr).

    On a terminal the line is rewritten in place; elsewhere only the final
    line is written, so logs stay short.
    """
    stream = stream or sys.stderr
    live = stream.isatty()

    def report(t_done: float, t_total: float) -> None:
        final = t_done >= t_total
        if live or final:
            stream.write(f"\r{label}: {t_done:6.2f} / {t_total:.2f} s simulated" + ("\n" if final else ""))
            stream.flush()

    return report
