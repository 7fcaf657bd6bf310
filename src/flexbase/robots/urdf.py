"""Robots described by a URDF plus a robot TOML (SPEC section 6), and workspace reach.

A robot TOML names a URDF file, the URDF joints that are the base's elastic
deflection (``[[base]]`` tables, in order), the tip link and the task::

    urdf = "arm.urdf"            # relative to the TOML file
    tip_frame = "tool"           # a link, or a frame Pinocchio makes of the URDF (a joint's name)
    task = "position-3d"         # position-2d | position-3d | pose
    joint_damping = 0.05         # N m s/rad, a scalar or one value per arm joint (default 0.05)
    gravity = [0.0, 0.0, -9.81]  # optional, m/s^2 (default: none)

    [[base]]
    joint = "mount_x"            # a prismatic or revolute URDF joint
    stiffness = 2000.0           # N/m or N m/rad: a number (diagonal of K_b) or
                                 # a list of k numbers (this joint's row of K_b)
    damping = 2.0                # N s/m or N m s/rad, the same two forms for D_b

The list form of ``stiffness``/``damping`` is this module's addition to SPEC
section 6: it gives full (coupled) K_b and D_b matrices, which must be
symmetric.  The MuJoCo plant takes only diagonal ones (joint springs).

What fits: a serial chain (one joint per link, no branches with moving
joints, no closed loops) whose first k joints from the URDF root are the
base joints, in the ``[[base]]`` order, followed by the n arm joints in URDF
order; the tip (a link, or a frame Pinocchio makes of the URDF such as a
joint's) lies beyond the last arm joint.  Moving joints need a non-zero
axis.  ``continuous`` joints are read as unlimited ``revolute`` ones (one
coordinate per joint); joint limits are ignored.  Every link moved by a
joint needs a positive mass and a positive-definite inertia (after fixed
links are merged into it), and the arm must be able to move the tip in every task direction.  Anything else is
a one-line :class:`~flexbase.errors.FlexbaseError` naming what is wrong.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..errors import FlexbaseError
from ..files import read_toml
from .model import TASKS, Robot, as_float_array

_KEYS = ("urdf", "tip_frame", "task", "joint_damping", "gravity", "base")
#: Arm joint damping when the robot TOML gives none [N m s/rad] (SPEC section 6).
JOINT_DAMPING = 0.05
_BASE_KEYS = ("joint", "stiffness", "damping")
_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")
#: Random arm configurations at which the task rank is checked.
_RANK_SAMPLES = 8


def _urdf_text(path: Path, mujoco_compiler: bool = False) -> str:
    """The URDF at ``path`` checked and normalised for both engines.

    Geometry (``visual``, ``collision``) is dropped (only inertias matter),
    ``continuous`` joints become unlimited ``revolute`` ones, and, for MuJoCo,
    a ``<mujoco><compiler .../></mujoco>`` element keeps every link a body
    and the inertias as written.
    """
    try:
        root = ET.parse(path).getroot()
    except FileNotFoundError:
        raise FlexbaseError(f"urdf: file not found: {path}") from None
    except OSError as exc:  # a folder, no permission
        raise FlexbaseError(f"urdf: cannot read {path}: {exc.strerror or exc}; allowed: a readable URDF file") from None
    except ET.ParseError as exc:
        raise FlexbaseError(f"urdf: {path} is not valid XML: {exc}") from None
    if root.tag != "robot":
        raise FlexbaseError(f"urdf: {path} has no <robot> root element")
    links = [link.get("name") for link in root.findall("link")]
    children = {}
    for joint in root.findall("joint"):
        name, kind = joint.get("name"), joint.get("type")
        if kind not in _JOINT_TYPES:
            raise FlexbaseError(f"urdf: joint {name!r} has type {kind!r}; allowed: {', '.join(_JOINT_TYPES)}")
        if kind != "fixed":
            _check_axis(joint)
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None or parent.get("link") not in links or child.get("link") not in links:
            raise FlexbaseError(f"urdf: joint {name!r} must name an existing parent and child link")
        child = child.get("link")
        if child in children:
            raise FlexbaseError(
                f"urdf: link {child!r} is the child of joints {children[child]!r} and {name!r} "
                "(a closed chain); only serial chains are supported"
            )
        children[child] = name
        if kind == "continuous":
            joint.set("type", "revolute")
            for old in joint.findall("limit"):
                joint.remove(old)
            ET.SubElement(joint, "limit", lower="-1e9", upper="1e9", effort="1e9", velocity="1e9")
    roots = [link for link in links if link not in children]
    if len(roots) != 1:
        raise FlexbaseError(f"urdf: the links must form one tree with one root, found roots {roots}")
    for link in root.findall("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    if mujoco_compiler:
        for el in root.findall("mujoco"):
            root.remove(el)
        extra = ET.SubElement(root, "mujoco")
        ET.SubElement(extra, "compiler", discardvisual="true", fusestatic="false", balanceinertia="false",
                      inertiafromgeom="false", angle="radian")
    return ET.tostring(root, encoding="unicode")


def _check_axis(joint) -> None:
    """Raise unless a moving URDF joint's ``<axis xyz>`` (default 1 0 0) is three finite numbers, not all zero."""
    axis = joint.find("axis")
    xyz = "1 0 0" if axis is None else axis.get("xyz", "1 0 0")
    try:
        vec = np.array(xyz.split(), dtype=float)
    except ValueError:
        vec = np.zeros(0)
    if vec.shape != (3,) or not np.all(np.isfinite(vec)) or not np.linalg.norm(vec) > 0:
        raise FlexbaseError(f"urdf: joint {joint.get('name')!r} has axis xyz={xyz!r}; allowed: three finite numbers, not all zero")


def _joint_kind(model, j: int) -> str:
    """``prismatic`` or ``revolute`` for Pinocchio joint ``j``."""
    return "prismatic" if model.joints[j].shortname().startswith("JointModelP") else "revolute"


def _build(path: Path, base_joints: tuple, tip_frame: str):
    """Pinocchio model of the URDF at ``path`` after every structural check.

    Returns
    -------
    model : pinocchio.Model
    tip : int
        Frame index of the tip link.
    arm_root : int
        Joint index of the first arm joint.
    """
    import pinocchio as pin

    text = _urdf_text(path)
    try:
        model = pin.buildModelFromXML(text)
    except (RuntimeError, ValueError) as exc:
        raise FlexbaseError(f"urdf: Pinocchio cannot read {path}: {str(exc).splitlines()[0]}") from None
    names = list(model.names)[1:]
    k = len(base_joints)
    for b in base_joints:
        if b not in names:
            raise FlexbaseError(f"base.joint: {b!r} is not a moving joint of {path.name}; allowed: {', '.join(names)}")
    if tuple(names[:k]) != tuple(base_joints):
        raise FlexbaseError(
            f"base.joint: the base joints must be the first joints from the URDF root, in [[base]] order; "
            f"the URDF's moving joints are, from the root: {', '.join(names)}"
        )
    for j in range(2, model.njoints):
        if model.parents[j] != j - 1:
            raise FlexbaseError(
                f"urdf: not a serial chain: joint {model.names[j]!r} hangs from {model.names[model.parents[j]]!r}, "
                f"not from the joint before it ({model.names[j - 1]!r})"
            )
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        if not inertia.mass > 0 or np.any(np.linalg.eigvalsh(inertia.inertia) <= 0):
            raise FlexbaseError(
                f"urdf: the link moved by joint {model.names[j]!r} has zero or missing inertia "
                f"(mass {inertia.mass:g} kg); every moving link needs mass > 0 and a positive-definite inertia"
            )
    last = model.njoints - 1
    named = [i for i, f in enumerate(model.frames) if f.name == tip_frame]
    if not named:
        beyond = [f.name for f in model.frames if f.parentJoint == last and last > k]
        raise FlexbaseError(f"tip_frame: {tip_frame!r} is not a link or frame of {path.name}; "
                            f"allowed (the links and frames beyond the last arm joint): {', '.join(beyond) or 'none'}")
    tip = min(named, key=lambda i: model.frames[i].type != pin.FrameType.BODY)  # the link if a joint shares its name
    if model.frames[tip].parentJoint != last or last <= k:
        raise FlexbaseError(
            f"tip_frame: {tip_frame!r} is not beyond the last arm joint {model.names[last]!r}; "
            "the tip must be moved by every arm joint"
        )
    return model, tip, k + 1


def _check_task_rank(model, tip: int, k: int, task: str, seed: int = 0) -> None:
    """Raise if the arm cannot move the tip in all ``task`` directions at any of a few random configurations."""
    import pinocchio as pin

    m = TASKS[task]
    data = model.createData()
    rng = np.random.default_rng(seed)
    rank = 0
    for _ in range(_RANK_SAMPLES):
        q = np.concatenate([np.zeros(k), rng.uniform(-np.pi, np.pi, model.nq - k)])
        J = pin.computeFrameJacobian(model, data, q, tip, pin.LOCAL_WORLD_ALIGNED)[:m, k:]
        rank = max(rank, np.linalg.matrix_rank(J, tol=1e-9))
    if rank < m:
        raise FlexbaseError(
            f"task: {task} needs the tip to move in {m} directions, but the arm's joints move it in only {rank}; "
            f"allowed: a task of at most {rank} dimensions ({', '.join(t for t, d in TASKS.items() if d <= rank) or 'none'})"
        )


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
            raise FlexbaseError(f"{name}: must be a number or a list of {k} numbers (row {i + 1} of the matrix), got {row!r}")
    return out


def load_robot_toml(path: Path) -> Robot:
    """A :class:`~flexbase.robots.model.Robot` from a robot TOML (see the module docstring).

    Raises
    ------
    FlexbaseError
        For unknown, missing or out-of-range keys, and for URDFs that do not fit.
    """
    path = Path(path)
    data = read_toml(path, "robot")
    for key in data:
        if key not in _KEYS:
            raise FlexbaseError(f"{key}: unknown key in robot file {path.name}; allowed: {', '.join(_KEYS)}")
    for key in ("urdf", "tip_frame", "task", "base"):
        if key not in data:
            raise FlexbaseError(f"{key}: required key is missing in robot file {path.name}")
    for key in ("urdf", "tip_frame", "task"):
        if not isinstance(data[key], str):
            raise FlexbaseError(f"{key}: must be a string, got {data[key]!r}")
    if data["task"] not in TASKS:
        raise FlexbaseError(f"task: must be one of {', '.join(TASKS)}, got {data['task']!r}")
    base = data["base"]
    if not isinstance(base, list) or not 1 <= len(base) <= 6 or not all(isinstance(b, dict) for b in base):
        raise FlexbaseError("base: must be 1 to 6 [[base]] tables (one per deflection direction)")
    for i, b in enumerate(base):
        for key in b:
            if key not in _BASE_KEYS:
                raise FlexbaseError(f"base[{i}].{key}: unknown key; allowed: {', '.join(_BASE_KEYS)}")
        for key in _BASE_KEYS:
            if key not in b:
                raise FlexbaseError(f"base[{i}].{key}: required key is missing")
        if not isinstance(b["joint"], str):
            raise FlexbaseError(f"base[{i}].joint: must be a joint name, got {b['joint']!r}")
    joints = tuple(b["joint"] for b in base)
    if len(set(joints)) != len(joints):
        raise FlexbaseError(f"base.joint: each base joint may appear once, got {list(joints)}")
    k = len(joints)
    urdf = (path.parent / data["urdf"]).resolve()
    model, tip, _ = _build(urdf, joints, data["tip_frame"])
    robot = Robot(
        name=str(path.resolve()),
        k=k,
        n=model.nv - k,
        task=data["task"],
        K_b=_matrix_rows("stiffness", [b["stiffness"] for b in base], k),
        D_b=_matrix_rows("damping", [b["damping"] for b in base], k),
        D_m=data.get("joint_damping", JOINT_DAMPING),
        gravity=data.get("gravity", np.zeros(3)),
        urdf=urdf,
        base_joints=joints,
        tip_frame=data["tip_frame"],
    )
    _check_task_rank(model, tip, k, robot.task)
    return robot


def urdf_model(robot: Robot):
    """Pinocchio model of a URDF robot: ``(pin.Model, tip frame index, arm root joint index)``."""
    return _build(robot.urdf, robot.base_joints, robot.tip_frame)


def prismatic_mask(robot: Robot) -> np.ndarray:
    """Which base directions are translations, (k,) bool (planar chains: all)."""
    if robot.planar is not None:
        return np.ones(robot.k, dtype=bool)
    model = urdf_model(robot)[0]
    return np.array([_joint_kind(model, j) == "prismatic" for j in range(1, robot.k + 1)])


def urdf_mujoco(robot: Robot, timestep: float):
    """The MuJoCo model of a URDF robot, integrating at ``timestep`` [s] by RK4.

    Built from the same (normalised) URDF; the base joints get their
    springs (``stiffness``, ``springref = 0``) and dampers, the arm joints
    their damping, joint limits, friction, armature and contacts are off, and
    a site named like the tip frame marks the tip (on the link that carries
    it, at the frame's placement).  K_b and D_b must be diagonal (checked by
    :func:`flexbase.plants.mujoco_plant.build_mujoco`).
    """
    import mujoco
    import pinocchio as pin

    model, tip, _ = urdf_model(robot)
    spec = mujoco.MjSpec.from_string(_urdf_text(robot.urdf, mujoco_compiler=True))
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.gravity = robot.gravity
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    pin_names = list(model.names[1:])
    names = [j.name for j in spec.joints]
    if names != pin_names:
        raise FlexbaseError(f"urdf: MuJoCo orders the joints {names}, Pinocchio {pin_names}; cannot pair them")
    for i, joint in enumerate(spec.joints):
        joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        joint.frictionloss = 0.0
        joint.armature = 0.0
        joint.springref = 0.0
        base = i < robot.k
        # linear coefficient first (MuJoCo 4 takes up to three polynomial coefficients)
        joint.stiffness = [robot.K_b[i, i] if base else 0.0, 0.0, 0.0]
        joint.damping = [robot.D_b[i, i] if base else robot.D_m[i - robot.k], 0.0, 0.0]
    frame = model.frames[tip]
    link = next(f for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint == frame.parentJoint)
    offset = link.placement.actInv(frame.placement)
    quat = pin.Quaternion(offset.rotation)
    spec.body(link.name).add_site(name=robot.tip_frame, pos=offset.translation, quat=[quat.w, quat.x, quat.y, quat.z])
    return spec.compile()


def reach_of(robot: Robot) -> tuple[np.ndarray, float, float]:
    """Centre (3,) [m], inner and outer reach of the tip [m] around the first arm joint, base at equilibrium.

    Planar chains: the exact annulus around joint 1.  URDF robots: the
    first arm joint's position with every joint at zero, inner reach 0 and
    outer reach the sum of the joint-to-joint offsets from it to the tip
    (infinite if an arm joint is prismatic).
    """
    if robot.planar is not None:
        inner, outer = robot.reach()
        return np.zeros(3), inner, outer
    import pinocchio as pin

    model, tip, arm_root = urdf_model(robot)
    data = model.createData()
    pin.forwardKinematics(model, data, np.zeros(model.nq))
    centre = data.oMi[arm_root].translation.copy()
    if any(_joint_kind(model, j) == "prismatic" for j in range(arm_root, model.njoints)):
        return centre, 0.0, float("inf")
    offsets = [np.linalg.norm(model.jointPlacements[j].translation) for j in range(arm_root + 1, model.njoints)]
    outer = float(sum(offsets) + np.linalg.norm(model.frames[tip].placement.translation))
    return centre, 0.0, outer
