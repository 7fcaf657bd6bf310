"""Scenarios: a robot, a path, a controller and its gains, and how to simulate (SPEC sections 3 and 6)."""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..controllers import check_gains, control_params, get_controller
from ..controllers.base import VS_CUTOFF
from ..errors import FlexbaseError
from ..files import named_or_path, read_summary, read_toml, shipped_files
from ..plants import PLANTS
from ..robots.model import Robot
from ..robots.schema import load_robot
from ..values import as_float_array, check_finite_positive, choice, per_axis, scalar, square_matrix
from .events import carried_at_start, check_times, disturbance_table, payload_table, read_disturbances, read_payloads
from .limits import LimitSettings
from .log import log_columns, log_width
from .paths import PATH_TYPES, path_keys

#: Largest ``simulation.substeps`` (a 1 microsecond plant step at the default 1 kHz control rate).
MAX_SUBSTEPS = 1000
#: Most control steps of one run (its buffers alone would exceed 100 GB).
MAX_STEPS = 1e9
#: Default memory budget of a run: this share of the machine's physical RAM.
MEMORY_SHARE = 0.25
BASE_ACCELERATION = ("model", "measured")


@dataclass(frozen=True, eq=False)
class Scenario:
    """Everything one closed-loop run needs.

    Attributes
    ----------
    name : str
    robot : Robot
    controller : str
        A controller's name (``flexbase list``; :mod:`flexbase.controllers`).
    plant : str
        A plant's name (:data:`flexbase.plants.PLANTS`: ``pinocchio`` or ``mujoco``).
    q0 : ndarray, shape (n,)
        Initial joint angles [rad].
    xi0, vb0 : ndarray, shape (k,)
        Initial base deflection [m or rad] and velocity [m/s or rad/s]; xi0
        defaults to ``xi_eq`` (``initial.xi`` omitted), vb0 to rest.
    xi_eq : ndarray, shape (k,)
        Static equilibrium of the base under gravity with the arm at q0 [m or
        rad] (SPEC section 7; zero without gravity), found by
        :func:`flexbase.dynamics.pinocchio.base_equilibrium` from xi0 when given.
    duration : float
        Path duration T [s]: the time of the path's last point (``line``, ``circle``, ``hold``: the key
        ``duration``; ``waypoints``: the last of ``times``; ``trajectory``: the file's last t).
    displacement : ndarray, shape (m,), or None
        ``line`` paths: straight-line tip displacement, inertial frame [m]; for the pose
        task 3 values [m] then a rotation vector [rad] (see :func:`flexbase.loop.paths.line_displacement`).
    settle : float
        Time simulated after the path ends [s].
    control_rate : float
        Control sampling rate [Hz], zero-order hold on the torque.
    kp, kv : ndarray, shape (m,)
        Tip feedback gains [s^-2], [s^-1].
    G_b : ndarray, shape (k, k), or None
        Vibration-suppression gain [kg/s]; None (``gains.g_b`` not set): the
        gain rule's (:mod:`flexbase.controllers.gain_rule`) on the controller's model at the start.
    b_b_threshold : float or None
        The paper's switching rule: vibration suppression off while ``|b_b| = 1/|det J_vs|`` exceeds it
        [1/(kg m^3) for paper-3r; its unit depends on the robot]; None: not used.
    vs_cutoff : float
        The scale-free switching rule: vibration suppression acts in every base direction whose coupling to
        the self-motion, normalised, is at least this (dimensionless, 0 to 1;
        :func:`flexbase.controllers.nullspace.coupled_directions`); 0: every direction (the paper's rule alone).
        Default :data:`~flexbase.controllers.base.VS_CUTOFF`, or 0 where ``b_b_threshold`` is given.
    controller_gains : dict
        The controller's own gains by name (its declaration's ``gains``; the
        others take their defaults, or the gain rule's), from the scenario's ``[gains]`` table.
    substeps : int
        RK4 steps per control step.
    max_joint_speed : float
        Divergence bound on ``|dq|`` [rad/s].
    base_acceleration : str
        ``model`` (predicted, the algebraic loop solved exactly) or
        ``measured`` (the last sample's plant value plus noise).
    accel_noise : float
        Standard deviation of the measured base acceleration's noise [m/s^2];
        > 0 only with ``base_acceleration = "measured"``.
    velocity_noise : float
        Standard deviation of noise on the measured base velocity [m/s]
        (the control law reads it with either ``base_acceleration``).
    torque_limit : ndarray, shape (n,), or None
        Joint torque saturation [N m]; None for none.
    seed : int
        Seed of every random draw of the run, >= 0.
    log_rate : float or None
        Logged samples per second [Hz] (a whole divisor of ``control_rate``
        giving a whole number of samples in ``t_total``); None logs every
        control sample.  Decimates the result and ``timeseries.csv`` of
        long runs; the summary metrics are taken over the logged samples.
    path_type : str
        The ``[path] type``, a name of :data:`flexbase.loop.paths.PATH_TYPES`.
    path_keys : dict
        The path type's own ``[path]`` keys that are no field here, by name (checked).
    disturbances : tuple of Disturbance
        The ``[[disturbance]]`` tables (:class:`flexbase.loop.events.Disturbance`; dicts are read and checked).
    payloads : tuple of CarriedPayload
        The ``[[payload]]`` tables (:class:`flexbase.loop.events.CarriedPayload`; dicts are read and checked).
    limits : LimitSettings
        The ``[limits]`` table (:class:`flexbase.loop.limits.LimitSettings`; a dict is read and checked;
        default: the URDF's limits, reported).
    """

    name: str
    robot: Robot
    q0: np.ndarray
    duration: float | None = None
    displacement: np.ndarray | None = None
    controller: str = "pinv-vs"
    plant: str = "pinocchio"
    settle: float = 3.0
    control_rate: float = 1000.0
    xi0: np.ndarray | None = None
    vb0: np.ndarray | None = None
    kp: np.ndarray | float = 20000.0
    kv: np.ndarray | float = 200.0
    G_b: np.ndarray | float | None = None
    b_b_threshold: float | None = None
    vs_cutoff: float | None = None
    controller_gains: dict = field(default_factory=dict)
    substeps: int = 1
    max_joint_speed: float = 1000.0
    base_acceleration: str = "model"
    accel_noise: float = 0.0
    velocity_noise: float = 0.0
    torque_limit: np.ndarray | float | None = None
    seed: int = 0
    log_rate: float | None = None
    path_type: str = "line"
    path_keys: dict = field(default_factory=dict)
    disturbances: tuple = ()
    payloads: tuple = ()
    limits: LimitSettings | dict | None = None
    xi_eq: np.ndarray = field(init=False)
    xi0_given: bool = field(init=False)
    vs_cutoff_given: bool = field(init=False)

    def __post_init__(self):
        r = self.robot
        get_controller(self.controller)
        choice("plant", self.plant, PLANTS)
        self._check_path()
        choice("simulation.base_acceleration", self.base_acceleration, BASE_ACCELERATION)
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        set_("q0", as_float_array("initial.q", self.q0, r.n))
        set_("xi0_given", self.xi0 is not None)
        xi0 = as_float_array("initial.xi", self.xi0, r.k) if self.xi0_given else None
        set_("vb0", np.zeros(r.k) if self.vb0 is None else as_float_array("initial.vb", self.vb0, r.k))
        set_("disturbances", read_disturbances(self.disturbances, r.k))
        set_("payloads", read_payloads(self.payloads))
        set_("limits", LimitSettings.from_table(self.limits))
        for name, label in (
            ("control_rate", "control_rate"),
            ("max_joint_speed", "simulation.max_joint_speed"),
        ):
            value = scalar(label, getattr(self, name))
            if value <= 0:
                raise FlexbaseError(f"{label}: must be > 0, got {value}")
            set_(name, value)
        for name, label in (
            ("settle", "settle"),
            ("accel_noise", "simulation.accel_noise"),
            ("velocity_noise", "simulation.velocity_noise"),
        ):
            value = scalar(label, getattr(self, name))
            if value < 0:
                raise FlexbaseError(f"{label}: must be >= 0, got {value}")
            set_(name, value)
        if self.b_b_threshold is not None:
            threshold = scalar("gains.b_b_threshold", self.b_b_threshold)
            if threshold <= 0:
                raise FlexbaseError(f"gains.b_b_threshold: must be > 0, got {threshold}")
            set_("b_b_threshold", threshold)
        set_("vs_cutoff_given", self.vs_cutoff is not None)
        if self.vs_cutoff_given:
            cutoff = scalar("gains.vs_cutoff", self.vs_cutoff)
            if not 0 <= cutoff < 1:
                raise FlexbaseError(f"gains.vs_cutoff: must be from 0 to below 1 (dimensionless), got {cutoff}")
            set_("vs_cutoff", cutoff)
        else:  # the paper's rule alone where a scenario gives the paper's threshold (SPEC section 3), else scale-free
            set_("vs_cutoff", 0.0 if self.b_b_threshold is not None else VS_CUTOFF)
        for name in ("kp", "kv"):
            gains = per_axis(f"gains.{name}", getattr(self, name), r.m)
            if np.any(gains <= 0):
                raise FlexbaseError(f"gains.{name}: must be > 0, got {gains.tolist()}")
            set_(name, gains)
        if self.G_b is not None:
            G_b = square_matrix("gains.g_b", self.G_b, r.k)
            if np.any(np.linalg.eigvalsh((G_b + G_b.T) / 2) < 0):
                raise FlexbaseError(f"gains.g_b: must be >= 0 (positive semi-definite), got {G_b.tolist()}")
            set_("G_b", G_b)
        set_(
            "controller_gains", {name: scalar(f"gains.{name}", value) for name, value in self.controller_gains.items()}
        )
        check_gains(get_controller(self.controller), self.controller_gains)  # unknown gains: a one-line error now
        if self.accel_noise > 0 and self.base_acceleration != "measured":
            raise FlexbaseError(
                f"simulation.accel_noise: {self.accel_noise:g} m/s^2 is noise on the measured base acceleration, and "
                f"simulation.base_acceleration = {self.base_acceleration!r} takes the model's prediction instead; "
                "allowed: base_acceleration = \"measured\", or accel_noise = 0"
            )
        if self.torque_limit is not None:
            set_(
                "torque_limit",
                check_finite_positive(
                    "simulation.torque_limit", per_axis("simulation.torque_limit", self.torque_limit, r.n)
                ),
            )
        if not _whole(self.substeps) or not 1 <= self.substeps <= MAX_SUBSTEPS:
            raise FlexbaseError(
                f"simulation.substeps: must be a whole number from 1 to {MAX_SUBSTEPS}, got {self.substeps!r}"
            )
        if not _whole(self.seed) or self.seed < 0:
            raise FlexbaseError(f"simulation.seed: must be a whole number >= 0, got {self.seed!r}")
        steps = self.t_total * self.control_rate
        if not steps <= MAX_STEPS:
            raise FlexbaseError(
                f"control_rate: path.duration + settle = {self.t_total:g} s at {self.control_rate:g} Hz is "
                f"{steps:.3g} control steps; allowed: at most {MAX_STEPS:.0e} (shorten path.duration or settle, or "
                "lower control_rate)"
            )
        if self.duration * self.control_rate < 1 or abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
            raise FlexbaseError(
                f"control_rate: {self.control_rate:g} Hz must give at least one control step in path.duration and a "
                f"whole number of steps in path.duration + settle = {self.t_total:g} s"
            )
        check_times(self.disturbances, self.payloads, self.dt, self.t_total)
        set_("xi_eq", _equilibrium(r, self.q0, xi0, carried_at_start(self.payloads, self.dt)))
        set_("xi0", self.xi_eq.copy() if xi0 is None else xi0)
        if self.log_rate is not None:
            rate = scalar("simulation.log_rate", self.log_rate)
            stride, samples = self.control_rate / rate if rate > 0 else 0.0, self.t_total * rate
            if not (
                rate > 0
                and stride >= 1 - 1e-9
                and abs(stride - round(stride)) <= 1e-9 * stride
                and abs(samples - round(samples)) <= 1e-6 * max(1.0, samples)
                and round(samples) >= 1
            ):
                raise FlexbaseError(
                    f"simulation.log_rate: must be > 0 Hz, divide control_rate = {self.control_rate:g} Hz a whole "
                    "number of "
                    f"times and give a whole number >= 1 of samples in path.duration + settle = {self.t_total:g} s, "
                    f"got {self.log_rate!r}"
                )
            set_("log_rate", rate)

    def _check_path(self) -> None:
        """The ``[path]`` keys of :attr:`path_type` checked (required unless optional) and those of other types
        refused; ``duration`` from the type where it is not one of its keys."""
        path = PATH_TYPES[choice("path.type", self.path_type, PATH_TYPES)]
        keys, checked = dict(self.path_keys), {}
        for key, types in path_keys().items():
            value = getattr(self, key) if key in _FIELDS else keys.pop(key, None)
            if key in path.keys:
                if value is None and key not in path.optional:
                    raise FlexbaseError(f"path.{key}: required key is missing (path type {path.name})")
                checked[key] = path.keys[key](value, self.robot)
            elif value is not None:
                raise FlexbaseError(f"path.{key}: belongs to path type {' and '.join(types)}, not {path.name}; "
                                    f"allowed: {', '.join(['type', *path.keys])}")
        if keys:
            raise FlexbaseError(f"path.{sorted(keys)[0]}: unknown key; allowed: type, {', '.join(path_keys())}")
        if path.check is not None:
            path.check(checked, self.robot)
        for key, value in checked.items():
            if key in _FIELDS:
                object.__setattr__(self, key, value)
        object.__setattr__(self, "path_keys", {key: v for key, v in checked.items() if key not in _FIELDS})
        if "duration" not in path.keys:
            object.__setattr__(self, "duration", path.duration(checked))

    def path_values(self) -> dict:
        """The path type's own keys by name (``line``: ``displacement``, ``duration``), as checked."""
        return {key: getattr(self, key) if key in _FIELDS else self.path_keys[key]
                for key in PATH_TYPES[self.path_type].keys}

    @property
    def dt(self) -> float:
        """Control step [s]."""
        return 1.0 / self.control_rate

    @property
    def t_total(self) -> float:
        """Simulated time T + settle [s]."""
        return self.duration + self.settle

    def control_params(self, modes=None):
        """The :class:`~flexbase.structs.ControlParams` of this scenario's controller.

        ``modes`` (:class:`flexbase.controllers.gain_rule.BaseModes`, the
        controller's model at the start) gives the gains the scenario leaves to the rule.
        """
        return control_params(get_controller(self.controller), self.G_b, self.b_b_threshold, self.vs_cutoff,
                              self.controller_gains, modes)

    @property
    def steps(self) -> int:
        """Control steps of the whole run (the run logs steps + 1 samples at full rate)."""
        return int(round(self.t_total * self.control_rate))

    @property
    def log_stride(self) -> int:
        """Control samples per logged sample (1 without ``log_rate``)."""
        return 1 if self.log_rate is None else int(round(self.control_rate / self.log_rate))

    @property
    def log_rows(self) -> int:
        """Rows of the result and of ``timeseries.csv``."""
        return self.steps // self.log_stride + 1

    @property
    def log_columns(self) -> int:
        """Columns of ``timeseries.csv`` (:func:`flexbase.loop.log.log_columns`)."""
        r = self.robot
        return len(log_columns(r.k, r.n, r.m))

    def memory_estimate(self) -> int:
        """Bytes the run's arrays take: rows x columns x 8 bytes x arrays.

        The loop's log of every logged sample (:class:`~flexbase.loop.log.LoopLog`,
        :func:`~flexbase.loop.log.log_width` values a row), its sensor noise
        (2 k values per control sample, when there is noise), plus, twice, the
        logged rows times the CSV's columns (the result's arrays and the table
        ``timeseries.csv`` is written from).
        """
        r = self.robot
        noise = 2 * r.k * (self.steps + 1 if self.accel_noise > 0 or self.velocity_noise > 0 else 1)
        return 8 * (self.log_rows * (log_width(r.k, r.n, r.m) + 2 * self.log_columns) + noise)

    def check_memory(self, max_memory: float | None = None) -> None:
        """Raise a one-line error, before anything is allocated, if :meth:`memory_estimate` and what the process
        already holds (:func:`resident_memory`: the loaded libraries, ~0.2 GiB) exceed the budget together.

        Parameters
        ----------
        max_memory : float, optional
            The budget [bytes]; default :data:`MEMORY_SHARE` of the machine's RAM (:func:`memory_budget`).
        """
        budget = memory_budget(max_memory)
        need, held = self.memory_estimate(), resident_memory()
        if need + held > budget:
            raise FlexbaseError(
                f"--max-memory: the run needs about {need / 2**30:.3g} GiB ({self.steps + 1} control samples, "
                f"{self.log_rows} logged) beside the {held / 2**30:.3g} GiB this process holds, above the budget of "
                f"{budget / 2**30:.3g} GiB; allowed: a shorter run "
                "(path.duration, settle), a lower control_rate or [simulation] log_rate, or a larger --max-memory"
            )

    def settings(self, gains: dict | None = None) -> dict:
        """The scenario in the layout of a scenario TOML (SPEC section 6), every key with the value that runs.

        :func:`scenario_from_dict` reads it back to an equal scenario (the
        robot by its name: a preset, or the robot TOML's absolute path).
        ``[gains]`` holds the controller's own gains too, defaults included;
        ``gains``, the ``[gains]`` values a run resolved (``g_b`` and the
        gain rule's, :attr:`flexbase.loop.setup.RunInfo.settings_gains`), are
        written over them, so that the settings re-run that run exactly.
        """
        values = {"robot": self.robot.name}
        for key, name in _TOP.items():
            if name:
                values[key] = getattr(self, name)
        for table, keys in _TABLES.items():
            values[table] = {key: getattr(self, name) for key, name in keys.items() if getattr(self, name) is not None}
        values["path"].update(self.path_values())
        law = get_controller(self.controller)
        values["gains"].update({g.name: g.default for g in law.gains if not g.rule})
        values["gains"].update({**self.controller_gains, **(gains or {})})
        values["limits"] = self.limits.table()
        if self.disturbances:
            values["disturbance"] = [disturbance_table(d) for d in self.disturbances]
        if self.payloads:
            values["payload"] = [payload_table(p) for p in self.payloads]
        return _plain(values)

    def replace(self, **changes) -> Scenario:
        """A copy with some fields changed (validated again; a defaulted xi0 is the new equilibrium, a defaulted
        vs_cutoff the new default, a duration the path type derives is derived again)."""
        if not self.xi0_given:
            changes.setdefault("xi0", None)
        if not self.vs_cutoff_given:
            changes.setdefault("vs_cutoff", None)
        if "duration" not in PATH_TYPES[changes.get("path_type", self.path_type)].keys:
            changes.setdefault("duration", None)
        return dataclasses.replace(self, **changes)


_FIELDS = {f.name for f in dataclasses.fields(Scenario)}


def _equilibrium(robot: Robot, q0: np.ndarray, xi_start: np.ndarray | None, payloads: tuple) -> np.ndarray:
    """The base's static equilibrium (k,) under gravity with the arm at ``q0`` carrying ``payloads``
    (:class:`flexbase.dynamics.loads.Payload`); zero without gravity."""
    if not np.any(robot.gravity):
        return np.zeros(robot.k)
    from ..dynamics import model_for
    from ..dynamics.loads import carry
    from ..dynamics.pinocchio import base_equilibrium

    model = model_for(robot, compiled=False, loads=True)
    carry(model, payloads)
    return base_equilibrium(model.pinocchio, q0, xi_start)


def _plain(value):
    """``value`` with numpy arrays and numbers as lists and Python numbers (for JSON and TOML)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (np.ndarray, np.generic)):
        return value.tolist()
    return value


def resident_memory() -> float:
    """The memory this process holds now [bytes]: its resident set (Linux's /proc/self/statm), elsewhere its peak
    resident set so far (``getrusage``)."""
    try:
        with open("/proc/self/statm") as f:
            return float(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except OSError:
        import resource
        import sys

        peak = float(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
        return peak if sys.platform == "darwin" else 1024.0 * peak  # bytes on macOS, KiB elsewhere


def memory_budget(max_memory: float | None = None) -> float:
    """``max_memory`` [bytes] checked, or by default :data:`MEMORY_SHARE` of the machine's physical RAM."""
    if max_memory is None:
        return MEMORY_SHARE * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    budget = scalar("--max-memory", max_memory)
    if budget <= 0:
        raise FlexbaseError(f"--max-memory: must be > 0 bytes, got {max_memory!r}")
    return budget


def _whole(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


# TOML layout: table -> {key: Scenario field}; whole tables and arrays of tables -> Scenario field (checked there)
_WHOLE = {"limits": "limits", "disturbance": "disturbances", "payload": "payloads"}
_TOP = {"robot": None, "controller": "controller", "plant": "plant", "settle": "settle", "control_rate": "control_rate"}
_TABLES = {
    "initial": {"q": "q0", "xi": "xi0", "vb": "vb0"},
    "path": {"type": "path_type"},  # and the path types' own keys (loop/paths.py)
    "gains": {"kp": "kp", "kv": "kv", "g_b": "G_b", "b_b_threshold": "b_b_threshold", "vs_cutoff": "vs_cutoff"},
    "simulation": {
        "substeps": "substeps",
        "max_joint_speed": "max_joint_speed",
        "base_acceleration": "base_acceleration",
        "accel_noise": "accel_noise",
        "velocity_noise": "velocity_noise",
        "torque_limit": "torque_limit",
        "seed": "seed",
        "log_rate": "log_rate",
    },
}
_REQUIRED = ("robot", "initial.q", "path.type")  # and the path type's own keys (Scenario)


def scenario_from_dict(data: dict, name: str, relative_to: Path | None = None) -> Scenario:
    """A validated :class:`Scenario` from the parsed TOML layout of SPEC section 6.

    Raises
    ------
    FlexbaseError
        For unknown or missing keys and values out of range, naming the key.
    """
    kwargs = {"name": name}
    for key, value in data.items():
        if key in _TABLES:
            if not isinstance(value, dict):
                raise FlexbaseError(f"{key}: must be a table")
            for sub, sub_value in value.items():
                if key == "gains" and sub not in _TABLES[key]:  # a gain of the controller's own (checked by Scenario)
                    kwargs.setdefault("controller_gains", {})[sub] = sub_value
                    continue
                if key == "path" and sub not in _TABLES[key]:  # a path type's own key (checked by Scenario)
                    if sub in _path_files() and isinstance(sub_value, str) and relative_to is not None:
                        sub_value = str((Path(relative_to) / sub_value).resolve())
                    if sub in _FIELDS:
                        kwargs[sub] = sub_value
                    else:
                        kwargs.setdefault("path_keys", {})[sub] = sub_value
                    continue
                if sub not in _TABLES[key]:
                    raise FlexbaseError(f"{key}.{sub}: unknown key; allowed: {', '.join(_TABLES[key])}")
                kwargs[_TABLES[key][sub]] = sub_value
        elif key in _TOP:
            if _TOP[key]:
                kwargs[_TOP[key]] = value
        elif key in _WHOLE:
            kwargs[_WHOLE[key]] = value
        else:
            raise FlexbaseError(f"{key}: unknown key; allowed: {', '.join(list(_TOP) + list(_TABLES) + list(_WHOLE))}")
    for req in _REQUIRED:
        table, _, sub = req.partition(".")
        if (sub and sub not in data.get(table, {})) or (not sub and table not in data):
            raise FlexbaseError(f"{req}: required key is missing")
    return Scenario(robot=load_robot(data["robot"], relative_to), **kwargs)


def _path_files() -> set[str]:
    """The ``[path]`` keys that name files (:attr:`flexbase.loop.paths.PathType.files`), relative to the scenario."""
    return {key for path in PATH_TYPES.values() for key in path.files}


def builtin_scenarios() -> dict[str, Path]:
    """Shipped scenario files by name."""
    return shipped_files("scenarios")


def scenario_description(path: Path) -> str:
    """The first comment line of a scenario file."""
    first = path.read_text().splitlines()[0]
    return first.lstrip("# ").strip()


def load_scenario(spec: str | Path) -> Scenario:
    """A scenario by shipped name (``paper-slow``, ``paper-fast``, ...), TOML path, or result folder (its ``settings``).

    Examples
    --------
    The paper's first simulation: the tip 1 m in -x in T = 9 s, then 3 s at rest.

    >>> scenario = flexbase.load_scenario("paper-slow")
    >>> scenario.displacement.tolist(), scenario.duration, scenario.t_total, scenario.dt
    ([-1.0, 0.0], 9.0, 12.0, 0.001)
    """
    if str(spec) not in builtin_scenarios() and Path(spec).is_dir() and (Path(spec) / "summary.json").is_file():
        return scenario_from_run(spec)
    path = named_or_path(spec, "scenario", "scenarios")
    return scenario_from_dict(read_toml(path, "scenario"), path.stem, path.parent)


def scenario_from_run(folder: str | Path) -> Scenario:
    """The scenario that made a result folder, from its ``summary.json`` ``settings`` (named as the run was)."""
    summary = read_summary(Path(folder) / "summary.json", "scenario")
    if not isinstance(summary.get("settings"), dict):
        raise FlexbaseError(
            f"scenario: {folder}/summary.json has no settings (written by an older flexbase); "
            "allowed: a folder written by flexbase run, a scenario name or a .toml file"
        )
    return scenario_from_dict(summary["settings"], str(summary.get("scenario", Path(folder).name)))
