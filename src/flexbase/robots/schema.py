"""Robots by name or file: the presets, the shipped robot files and the robot TOML (SPEC sections 6 and 7).

A robot TOML names a URDF file (a path, or ``example-robot-data:NAME`` for a
robot of that package by its loader name), the tip frame and the task, and
the base's elasticity in one of two ways::

    urdf = "arm.urdf"            # relative to the TOML file, or "example-robot-data:panda"
    tip_frame = "tool"           # a link, or a joint of the URDF (Pinocchio makes a frame of each)
    task = "position-3d"         # position-2d | position-3d | pose
    joint_damping = 0.05         # N m s/rad, a scalar or one value per arm joint (default 0.05)
    gravity = [0.0, 0.0, -9.81]  # optional, m/s^2 (default: none)

    [mount]                      # SPEC section 7: an elastic platform generated under the URDF root link
    axes = ["x", "y", "ry"]      # x y z (translations), rx ry rz (rotations), in order
    mass = 12.0                  # kg, the platform (the only massive mount body)
    inertia = [0.3, 0.3, 0.5]    # kg m^2 about the platform origin: 3 principal values or 3x3
    stiffness = [8000.0, 8000.0, 1500.0]  # per axis (N/m, N m/rad) or k x k (symmetric positive definite)
    damping = [5.0, 5.0, 1.0]    # the same for D_b (positive semi-definite)
    origin = [0, 0, 0, 0, 0, 0]  # optional: x y z [m] roll pitch yaw [rad] of the mount's rest pose

    [lock]                       # optional: positions [m or rad] of moving joints off the arm
    panda_finger_joint1 = 0.02

or, instead of ``[mount]``, ``[[base]]`` tables naming URDF joints (SPEC section 6)::

    [[base]]
    joint = "mount_x"            # a prismatic or revolute URDF joint
    stiffness = 2000.0           # N/m or N m/rad: a number (diagonal of K_b) or
                                 # a list of k numbers (this joint's row of K_b)
    damping = 2.0                # N s/m or N m s/rad, the same two forms for D_b

The list form of ``stiffness``/``damping`` in ``[[base]]`` is this module's
addition to SPEC section 6: it gives full (coupled) K_b and D_b matrices,
which must be symmetric.  The MuJoCo plant takes only diagonal ones (joint springs).

The joints: the moving joints on the path from the URDF root to the tip are
the base joints (``[[base]]``: the first k of them, in the ``[[base]]`` order)
then the n arm joints; with ``[mount]`` they are all arm joints and the k
mount joints come first.  Every other moving joint (fingers, a second arm, a
head) is locked: fixed at its ``[lock]`` value (within the joint's limits
where it has them), else 0, else the limit nearest to 0.  The URDF is read
and checked by :mod:`flexbase.robots.urdf_xml` and built into the Pinocchio
model both engines share by :mod:`flexbase.robots.build`; anything that does
not fit is a one-line :class:`~flexbase.errors.FlexbaseError` naming what is
wrong.
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..errors import FlexbaseError
from ..files import read_toml, shipped_files
from ..values import as_float_array, choice
from .build import check_task_rank, urdf_model
from .model import PRESETS, TASKS, Mount, Robot
from .urdf_xml import lock_values, mount_names, moving_joints, path_joints, read_urdf

_KEYS = ("urdf", "tip_frame", "task", "joint_damping", "gravity", "base", "mount", "lock")
#: Arm joint damping when the robot TOML gives none [N m s/rad] (SPEC section 6).
JOINT_DAMPING = 0.05
_BASE_KEYS = ("joint", "stiffness", "damping")
_MOUNT_KEYS = ("axes", "mass", "inertia", "stiffness", "damping", "origin")
_MOUNT_REQUIRED = ("axes", "mass", "inertia", "stiffness", "damping")
#: ``urdf = "example-robot-data:NAME"``: a robot of the example-robot-data package by its loader name.
EXAMPLE_ROBOT_DATA = "example-robot-data:"


def load_robot(spec: str, relative_to: Path | None = None) -> Robot:
    """A robot from a preset name, the name of a shipped robot TOML, or a robot TOML path.

    Parameters
    ----------
    spec : str
        Preset name (see :data:`PRESETS`), shipped robot file name (stem of
        ``flexbase/data/robots/*.toml``, e.g. ``panda-mount``) or path to a robot TOML file.
    relative_to : Path, optional
        Folder that a relative TOML path is taken from.

    Examples
    --------
    The paper's arm (SPEC section 2): 3 joints on a base deflecting in x with K_b = 500 N/m.

    >>> robot = flexbase.load_robot("paper-3r")
    >>> robot.k, robot.n, robot.K_b.tolist(), robot.planar.link_lengths.tolist()
    (1, 3, [[500.0]], [0.4, 0.3, 0.2])
    """
    if not isinstance(spec, (str, Path)):
        raise FlexbaseError(f"robot: must be a preset name or a path to a robot TOML, got {spec!r}")
    spec = str(spec)
    if spec in PRESETS:
        return PRESETS[spec][0]()
    shipped = shipped_files("robots")
    if spec in shipped:
        return load_robot_toml(shipped[spec])
    path = Path(spec)
    if relative_to is not None and not path.is_absolute():
        path = relative_to / path
    if path.suffix != ".toml":
        raise FlexbaseError(
            f"robot: unknown preset {spec!r}; allowed: {', '.join([*PRESETS, *sorted(shipped)])} or a path to a robot "
            ".toml"
        )

    return load_robot_toml(path)


def load_robot_toml(path: Path) -> Robot:
    """A :class:`~flexbase.robots.model.Robot` from a robot TOML (see the module docstring).

    Raises
    ------
    FlexbaseError
        For unknown, missing or out-of-range keys, and for URDFs that do not fit.
    """
    path = Path(path)
    data = read_toml(path, "robot")
    if "preset" in data:
        return _preset_with_base(path, data)
    for key in data:
        if key not in _KEYS:
            raise FlexbaseError(f"{key}: unknown key in robot file {path.name}; allowed: {', '.join(_KEYS)}")
    for key in ("urdf", "tip_frame", "task"):
        if key not in data:
            raise FlexbaseError(f"{key}: required key is missing in robot file {path.name}")
        if not isinstance(data[key], str):
            raise FlexbaseError(f"{key}: must be a string, got {data[key]!r}")
    if "mount" in data and "base" in data:
        raise FlexbaseError(f"mount: robot file {path.name} gives both [mount] and [[base]]; allowed: one of them")
    if "mount" not in data and "base" not in data:
        raise FlexbaseError(
            f"base: required key is missing in robot file {path.name}; allowed: [[base]] tables or a [mount] table"
        )
    task, tip_frame = choice("task", data["task"], TASKS), data["tip_frame"]
    lock = data.get("lock", {})
    if not isinstance(lock, dict):
        raise FlexbaseError("lock: must be a [lock] table of joint name = position [m or rad]")
    urdf = _urdf_path(data["urdf"], path.parent)
    root = read_urdf(urdf)
    on_path = path_joints(root, tip_frame, urdf.name)
    mount = None
    if "mount" in data:
        mount = _mount_table(data["mount"])
        joints, K_b, D_b = mount.joints, data["mount"]["stiffness"], data["mount"]["damping"]
        taken = {el.get("name") for el in (*root.findall("link"), *root.findall("joint"))}
        for name in mount_names(mount):
            if name in taken:
                raise FlexbaseError(
                    f"mount.axes: the generated mount name {name!r} is already a link or joint of {urdf.name}; "
                    "allowed: a URDF without links or joints named mount_*"
                )
        arm = on_path
    else:
        joints, K_b, D_b = _base_tables(data["base"])
        moving = list(moving_joints(root))
        for b in joints:
            if b not in moving:
                raise FlexbaseError(
                    f"base.joint: {b!r} is not a moving joint of {urdf.name}; allowed: {', '.join(moving)}"
                )
        if tuple(on_path[: len(joints)]) != joints:
            raise FlexbaseError(
                f"base.joint: the base joints must be the first joints from the URDF root, in [[base]] order; "
                f"the URDF's moving joints from the root to tip_frame {tip_frame!r} are: {', '.join(on_path)}"
            )
        arm = on_path[len(joints):]
    if len(arm) <= TASKS[task]:
        raise FlexbaseError(
            f"task: {task} needs more than {TASKS[task]} arm joints for redundancy; the arm joints (the moving "
            f"joints from the URDF root to tip_frame {tip_frame!r}) are {len(arm)}: {', '.join(arm) or 'none'}"
        )
    robot = Robot(
        name=str(path.resolve()),
        k=len(joints),
        n=len(arm),
        task=task,
        K_b=K_b,
        D_b=D_b,
        D_m=data.get("joint_damping", JOINT_DAMPING),
        gravity=data.get("gravity", np.zeros(3)),
        urdf=urdf,
        base_joints=joints,
        tip_frame=tip_frame,
        mount=mount,
        locked=lock_values(root, on_path, lock, urdf.name),
    )
    model, tip, _ = urdf_model(robot)
    check_task_rank(model, tip, robot.k, robot.task)
    return robot


def _preset_with_base(path: Path, data: dict) -> Robot:
    """A preset with its base's K_b and D_b given by ``[[base]]`` tables (``stiffness``, ``damping``; the form
    ``flexbase identify --out`` writes for a preset)::

        preset = "paper-3r"
        [[base]]
        stiffness = [512.0]     # a number (diagonal) or this direction's row of K_b
        damping = [1.1]
    """
    for key in data:
        if key not in ("preset", "base"):
            raise FlexbaseError(f"{key}: unknown key in robot file {path.name} with a preset; allowed: preset, base")
    choice("preset", data["preset"], PRESETS)
    robot = PRESETS[data["preset"]][0]()
    base = data.get("base")
    if not isinstance(base, list) or len(base) != robot.k or not all(isinstance(b, dict) for b in base):
        raise FlexbaseError(
            f"base: {data['preset']} needs {robot.k} [[base]] tables (stiffness, damping), one per base direction"
        )
    for i, b in enumerate(base):
        _check_keys(b, f"base[{i}]", ("stiffness", "damping"), ("stiffness", "damping"))
    return replace(
        robot,
        name=str(path.resolve()),
        K_b=_matrix_rows("stiffness", [b["stiffness"] for b in base], robot.k),
        D_b=_matrix_rows("damping", [b["damping"] for b in base], robot.k),
    )


def _check_keys(table: dict, name: str, allowed: tuple, required: tuple) -> None:
    """Raise, naming ``name.key``, for a key of ``table`` not in ``allowed`` or a key of ``required`` missing."""
    for key in table:
        if key not in allowed:
            raise FlexbaseError(f"{name}.{key}: unknown key; allowed: {', '.join(allowed)}")
    for key in required:
        if key not in table:
            raise FlexbaseError(f"{name}.{key}: required key is missing")


def _matrix_rows(label: str, rows: list, k: int) -> np.ndarray:
    """K_b or D_b from one entry per base joint: a number (diagonal) or a list of k numbers (a row)."""
    out = np.zeros((k, k))
    for i, row in enumerate(rows):
        name = f"base[{i}].{label}"
        arr = as_float_array(name, row)
        if arr.ndim == 0:
            out[i, i] = arr
        elif arr.shape == (k,):
            out[i] = arr
        else:
            raise FlexbaseError(
                f"{name}: must be a number or a list of {k} numbers (row {i + 1} of the matrix), got {row!r}"
            )
    return out


def _base_tables(base) -> tuple[tuple, np.ndarray, np.ndarray]:
    """The ``[[base]]`` tables: the base joint names (k,), K_b and D_b (k, k)."""
    if not isinstance(base, list) or not 1 <= len(base) <= 6 or not all(isinstance(b, dict) for b in base):
        raise FlexbaseError("base: must be 1 to 6 [[base]] tables (one per deflection direction)")
    for i, b in enumerate(base):
        _check_keys(b, f"base[{i}]", _BASE_KEYS, _BASE_KEYS)
        if not isinstance(b["joint"], str):
            raise FlexbaseError(f"base[{i}].joint: must be a joint name, got {b['joint']!r}")
    joints = tuple(b["joint"] for b in base)
    if len(set(joints)) != len(joints):
        raise FlexbaseError(f"base.joint: each base joint may appear once, got {list(joints)}")
    k = len(joints)
    return (joints, _matrix_rows("stiffness", [b["stiffness"] for b in base], k),
            _matrix_rows("damping", [b["damping"] for b in base], k))


def _mount_table(mount) -> Mount:
    """The ``[mount]`` table as a :class:`~flexbase.robots.model.Mount` (its stiffness and damping are read by the
    caller)."""
    if not isinstance(mount, dict):
        raise FlexbaseError("mount: must be a [mount] table")
    _check_keys(mount, "mount", _MOUNT_KEYS, _MOUNT_REQUIRED)
    return Mount(
        axes=mount["axes"], mass=mount["mass"], inertia=mount["inertia"], origin=mount.get("origin", np.zeros(6))
    )


def example_robot_data_urdf(name: str) -> Path:
    """The URDF file of the example-robot-data robot ``name``, as that package's loader finds it.

    Raises
    ------
    FlexbaseError
        When the package is missing or ``name`` is not one of its URDF robots (the allowed names listed).
    """
    try:
        import example_robot_data as erd
    except ImportError:
        raise FlexbaseError(
            "urdf: example-robot-data:NAME needs the Python package example-robot-data-loaders "
            "(pip install example-robot-data-loaders); allowed otherwise: a path to a URDF file"
        ) from None
    names = sorted(n for n, loader in erd.ROBOTS.items() if getattr(loader, "urdf_filename", ""))
    if name not in names:
        raise FlexbaseError(f"urdf: unknown example-robot-data robot {name!r}; allowed: {', '.join(names)}")
    loader = erd.ROBOTS[name]
    sub = os.path.join(loader.path, loader.urdf_subpath, loader.urdf_filename)
    try:
        return (Path(erd.getModelPath(sub)) / sub).resolve()
    except OSError:
        raise FlexbaseError(f"urdf: example-robot-data robot {name!r}: {sub} is not installed") from None


def _urdf_path(spec: str, folder: Path) -> Path:
    """``urdf`` of a robot TOML: ``example-robot-data:NAME`` or a path relative to ``folder``."""
    if spec.startswith(EXAMPLE_ROBOT_DATA):
        return example_robot_data_urdf(spec[len(EXAMPLE_ROBOT_DATA):])
    return Path(os.path.realpath(folder / spec))  # not Path.resolve: it raises on a symlink loop (reading says why)
