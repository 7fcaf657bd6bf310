"""Robots described by a URDF plus a robot TOML (SPEC sections 6 and 7), and workspace reach.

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
where it has them), else 0, else the limit nearest to 0.  Both engines read one normalised URDF (:func:`urdf_text`):
locked joints made fixed with their position folded into the joint origin,
``continuous`` joints read as unlimited ``revolute`` ones, geometry dropped
(meshes are never needed), joint limits ignored.  Links and joints need
names of their own and must form one tree; every number of an
``<inertial>`` and of a joint's ``<origin>``, ``<axis>`` and ``<limit>``
lower and upper must be finite and at most ``MAX_MAGNITUDE`` (urdfdom would
read a word as 0); the URDF is a regular file of at most 16 MiB.  Moving
joints need a non-zero axis; an arm joint may not mimic another.  Every link moved by an
arm joint needs a positive mass and a positive-definite inertia (after fixed
links are merged into it), the mass matrix must be positive definite, and the
arm must be able to move the tip in every task direction.  Anything else is
a one-line :class:`~flexbase.errors.FlexbaseError` naming what is wrong.
"""

from __future__ import annotations

import os
import sys
import tempfile
import weakref
import xml.etree.ElementTree as ET
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..errors import FlexbaseError
from ..files import read_input, read_toml
from .model import MAX_MAGNITUDE, MOUNT_AXES, TASKS, Mount, Robot, as_float_array, choice, scalar

_KEYS = ("urdf", "tip_frame", "task", "joint_damping", "gravity", "base", "mount", "lock")
#: Arm joint damping when the robot TOML gives none [N m s/rad] (SPEC section 6).
JOINT_DAMPING = 0.05
_BASE_KEYS = ("joint", "stiffness", "damping")
_MOUNT_KEYS = ("axes", "mass", "inertia", "stiffness", "damping", "origin")
_MOUNT_REQUIRED = ("axes", "mass", "inertia", "stiffness", "damping")
_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")
#: Smallest ratio of the smallest to the largest eigenvalue of the mass matrix at q = 0 (the shipped robots and the
#: arms of example-robot-data: above 6e-6).
_MIN_MASS_EIGENVALUE_RATIO = 1e-12
#: Random arm configurations at which the task rank is checked.
_RANK_SAMPLES = 8
#: ``urdf = "example-robot-data:NAME"``: a robot of the example-robot-data package by its loader name.
EXAMPLE_ROBOT_DATA = "example-robot-data:"
#: Name of the generated mount's platform (a link of the normalised URDF, a MuJoCo body).
PLATFORM = "mount_platform"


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


def _read_urdf(path: Path) -> ET.Element:
    """The ``<robot>`` element of the URDF at ``path`` after the structural checks (unique names, joint types, the
    numbers flexbase or the engines read, one tree)."""
    try:
        root = ET.fromstring(read_input(path, "urdf", "URDF"))
    except ET.ParseError as exc:
        raise FlexbaseError(f"urdf: {path} is not valid XML: {exc}") from None
    if root.tag != "robot":
        raise FlexbaseError(f"urdf: {path} has no <robot> root element")
    _check_numbers(root)
    _check_tree(root)
    return root


def _check_numbers(root: ET.Element) -> None:
    """Raise unless every number of the links' ``<inertial>`` and of the joints' ``<origin>``, ``<axis>`` and
    ``<limit>`` lower and upper (what flexbase and the engines read: geometry is dropped, other limits replaced)
    is finite and at most :data:`MAX_MAGNITUDE` (urdfdom reads a word as 0 and takes NaN)."""
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        where = f"link {link.get('name')!r} <inertial>"
        _origin_numbers(inertial.find("origin"), where)
        mass, inertia = inertial.find("mass"), inertial.find("inertia")
        if mass is not None:
            _numbers(mass, "value", 1, f"{where} <mass>")
        for attr in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
            if inertia is not None and inertia.get(attr) is not None:
                _numbers(inertia, attr, 1, f"{where} <inertia>")
    for joint in root.findall("joint"):
        name = joint.get("name")
        _origin_numbers(joint.find("origin"), f"joint {name!r}")
        if joint.get("type") != "fixed":
            _axis(joint)
        for limit in joint.findall("limit"):
            for attr in ("lower", "upper"):
                if limit.get(attr) is not None:
                    _numbers(limit, attr, 1, f"joint {name!r} <limit>")


def _check_tree(root: ET.Element) -> None:
    """Raise unless the links and joints have names of their own, the joints known types, and the joints connect
    the links into one tree."""
    links = _names(root, "link")
    children, below = {}, {}
    for joint, name in zip(root.findall("joint"), _names(root, "joint")):
        kind = joint.get("type")
        if kind not in _JOINT_TYPES:
            raise FlexbaseError(f"urdf: joint {name!r} has type {kind!r}; allowed: {', '.join(_JOINT_TYPES)}")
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
        below.setdefault(parent.get("link"), []).append(child)
    roots = [link for link in links if link not in children]
    if len(roots) != 1:
        raise FlexbaseError(f"urdf: the links must form one tree with one root, found roots {roots}")
    reached, todo = set(roots), list(roots)
    while todo:
        for child in below.get(todo.pop(), []):
            if child not in reached:
                reached.add(child)
                todo.append(child)
    if len(reached) != len(links):
        loose = [link for link in links if link not in reached]
        raise FlexbaseError(f"urdf: links {loose} are not connected to the root link {roots[0]!r} (their joints form a "
                            "loop); allowed: links that form one tree")


def _names(root: ET.Element, tag: str) -> list[str]:
    """The names of the ``<tag>`` elements (links or joints) of a URDF; raise unless each has its own."""
    names = [el.get("name") for el in root.findall(tag)]
    if None in names:
        raise FlexbaseError(f"urdf: a <{tag}> has no name; allowed: every {tag} named")
    repeated = sorted({name for name in names if names.count(name) > 1})
    if repeated:
        raise FlexbaseError(f"urdf: {tag} names {repeated} are used more than once; allowed: a name per {tag}")
    return names


def _numbers(element, attr: str, count: int, where: str, default: str | None = None) -> np.ndarray:
    """The ``count`` numbers (count,) of attribute ``attr`` of a URDF element (``default`` where it has none).

    Raises
    ------
    FlexbaseError
        Naming the element unless there are ``count`` finite numbers of magnitude at most :data:`MAX_MAGNITUDE`.
    """
    text = element.get(attr, default) if element is not None else default
    try:
        values = np.array(str(text).split(), dtype=float)
    except ValueError:
        values = np.zeros(0)
    if values.shape != (count,) or not np.all(np.isfinite(values)) or np.any(np.abs(values) > MAX_MAGNITUDE):
        numbers = f"{count} finite numbers" if count > 1 else "a finite number"
        raise FlexbaseError(
            f"urdf: {where} has " + (f"no {attr}" if text is None else f"{attr}={text!r}")
            + f"; allowed: {numbers} of magnitude at most {MAX_MAGNITUDE:g}" + (" separated by spaces" if count > 1
                                                                               else "")
        )
    return values


def _origin_numbers(element, where: str) -> tuple[np.ndarray, np.ndarray]:
    """``xyz`` [m] and ``rpy`` [rad] (3,) of a URDF ``<origin>`` (default zero; no element: identity), checked."""
    return (_numbers(element, "xyz", 3, f"{where} <origin>", "0 0 0"),
            _numbers(element, "rpy", 3, f"{where} <origin>", "0 0 0"))


def _axis(joint) -> np.ndarray:
    """Unit axis (3,) of a moving URDF joint; raise unless ``<axis xyz>`` (default 1 0 0) is three finite numbers, not
    all zero."""
    axis = joint.find("axis")
    xyz = "1 0 0" if axis is None else axis.get("xyz", "1 0 0")
    try:
        vec = np.array(xyz.split(), dtype=float)
    except ValueError:
        vec = np.zeros(0)
    if vec.shape != (3,) or not np.all(np.isfinite(vec)) or not np.linalg.norm(vec) > 0:
        raise FlexbaseError(
            f"urdf: joint {joint.get('name')!r} has axis xyz={xyz!r}; allowed: three finite numbers, not all zero"
        )
    return vec / np.linalg.norm(vec)


def _moving(root: ET.Element) -> dict:
    """The moving joints of a URDF, name -> element, in file order."""
    return {j.get("name"): j for j in root.findall("joint") if j.get("type") != "fixed"}


def _path_joints(root: ET.Element, tip_frame: str, file: str) -> list[str]:
    """Names of the moving joints from the URDF root to the link of ``tip_frame`` (a link, else a joint's child
    link)."""
    joints = {j.get("name"): j for j in root.findall("joint")}
    links = [link.get("name") for link in root.findall("link")]
    if tip_frame in links:
        link = tip_frame
    elif tip_frame in joints:
        link = joints[tip_frame].find("child").get("link")
    else:
        raise FlexbaseError(
            f"tip_frame: {tip_frame!r} is not a link or joint of {file}; allowed: {', '.join(links + list(joints))}"
        )
    parent_joint = {j.find("child").get("link"): j for j in joints.values()}
    path = []
    while link in parent_joint:
        joint = parent_joint[link]
        if joint.get("type") != "fixed":
            path.append(joint.get("name"))
        link = joint.find("parent").get("link")
    return path[::-1]


def _lock_values(root: ET.Element, on_path: list[str], lock: dict, file: str) -> dict:
    """Positions [m or rad] of the moving joints off the path: ``[lock]``, else 0, else the limit nearest to 0."""
    moving = _moving(root)
    off_path = [name for name in moving if name not in on_path]
    for name in lock:
        if name in on_path:
            raise FlexbaseError(f"lock.{name}: is a base or arm joint (on the path from the URDF root to tip_frame), "
                                f"it cannot be locked; allowed: {', '.join(off_path) or 'none'}")
        if name not in moving:
            raise FlexbaseError(f"lock.{name}: not a moving joint of {file}; allowed: {', '.join(off_path) or 'none'}")
    values = {}
    for name in off_path:
        lower, upper = _limits(moving[name])
        if name in lock:
            values[name] = scalar(f"lock.{name}", lock[name])
            if lower < upper and not lower <= values[name] <= upper:
                raise FlexbaseError(f"lock.{name}: {values[name]:g} is outside the joint's limits [{lower:g}, "
                                    f"{upper:g}] (m or rad) in {file}; allowed: a position within them")
            continue
        values[name] = float(np.clip(0.0, lower, upper))
    return values


def _limits(joint) -> tuple[float, float]:
    """``lower``, ``upper`` of a moving URDF joint's ``<limit>`` [rad or m] (URDF's default 0, 0; a ``continuous``
    joint or one without ``<limit>``: -inf, inf)."""
    limit = joint.find("limit")
    if joint.get("type") == "continuous" or limit is None:
        return -np.inf, np.inf
    where = f"joint {joint.get('name')!r} <limit>"
    return float(_numbers(limit, "lower", 1, where, "0")[0]), float(_numbers(limit, "upper", 1, where, "0")[0])


def _origin(element):
    """The pose of a URDF ``<origin xyz rpy>`` (default identity) as a Pinocchio SE3."""
    import pinocchio as pin

    xyz, rpy = _origin_numbers(element, "<origin>")
    return pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz)


def _pose(pose: np.ndarray):
    """x y z [m] roll pitch yaw [rad] (6,) as a Pinocchio SE3."""
    import pinocchio as pin

    return pin.SE3(pin.rpy.rpyToMatrix(pose[3:]), pose[:3].copy())


def _lock(joint, value: float) -> None:
    """Make a moving URDF joint fixed at ``value`` [m or rad]: its motion folded into its ``<origin>``."""
    import pinocchio as pin

    axis = _axis(joint)
    if joint.get("type") == "prismatic":
        motion = pin.SE3(np.eye(3), axis * value)
    else:
        motion = pin.SE3(pin.exp3(axis * value), np.zeros(3))
    placement = _origin(joint.find("origin")) * motion
    for tag in ("origin", "axis", "limit", "mimic", "dynamics", "calibration", "safety_controller"):
        for el in joint.findall(tag):
            joint.remove(el)
    joint.set("type", "fixed")
    rpy = pin.rpy.matrixToRpy(placement.rotation)
    ET.SubElement(joint, "origin", xyz=" ".join(repr(float(a)) for a in placement.translation),
                  rpy=" ".join(repr(float(a)) for a in rpy))


def mount_names(mount: Mount) -> tuple:
    """The links and joints :func:`urdf_text` generates for ``mount``: (world link, joint and link per axis, fixed
    joint)."""
    return ("mount_world", *mount.joints, *(f"{j}_link" for j in mount.joints[:-1]), PLATFORM, f"{PLATFORM}_fixed")


def _prepend_mount(root: ET.Element, mount: Mount) -> None:
    """Add ``mount`` to a URDF as joints from a new root link to the platform link, fixed to the old root link.

    Each mount joint is a prismatic or unlimited revolute joint along or
    about its axis of its parent link's frame, the first at ``mount.origin``;
    the links between them are massless (no ``<inertial>``), the platform
    (the last one's) has the mount's mass and inertia.
    """
    children = {j.find("child").get("link") for j in root.findall("joint")}
    old_root = next(link.get("name") for link in root.findall("link") if link.get("name") not in children)
    num = lambda values: " ".join(repr(float(v)) for v in values)  # noqa: E731
    ET.SubElement(root, "link", name="mount_world")
    parent = "mount_world"
    for i, (axis, name) in enumerate(zip(mount.axes, mount.joints)):
        kind, direction = MOUNT_AXES[axis]
        child = PLATFORM if i == len(mount.axes) - 1 else f"{name}_link"
        joint = ET.SubElement(root, "joint", name=name, type=kind)
        ET.SubElement(joint, "parent", link=parent)
        ET.SubElement(joint, "child", link=child)
        ET.SubElement(joint, "origin", xyz=num(mount.origin[:3] if i == 0 else np.zeros(3)),
                      rpy=num(mount.origin[3:] if i == 0 else np.zeros(3)))
        ET.SubElement(joint, "axis", xyz=num(direction))
        ET.SubElement(joint, "limit", lower="-1e9", upper="1e9", effort="1e9", velocity="1e9")
        link = ET.SubElement(root, "link", name=child)
        parent = child
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=num([mount.mass]))
    inertia = mount.inertia
    ET.SubElement(inertial, "inertia", ixx=num([inertia[0, 0]]), ixy=num([inertia[0, 1]]), ixz=num([inertia[0, 2]]),
                  iyy=num([inertia[1, 1]]), iyz=num([inertia[1, 2]]), izz=num([inertia[2, 2]]))
    fixed = ET.SubElement(root, "joint", name=f"{PLATFORM}_fixed", type="fixed")
    ET.SubElement(fixed, "parent", link=PLATFORM)
    ET.SubElement(fixed, "child", link=old_root)


def urdf_text(robot: Robot, mujoco_compiler: bool = False, with_mount: bool = False) -> str:
    """The normalised URDF of a URDF robot, read by both engines.

    Locked joints (``robot.locked``) become fixed joints with their position
    folded into the joint origin, ``continuous`` joints become ``revolute``
    ones, every other moving joint gets the same wide limits in place of its
    own or none (limits are ignored), geometry (``visual``, ``collision``) is dropped (only
    inertias matter) and, for MuJoCo, a ``<mujoco><compiler .../></mujoco>``
    element keeps every link a body and the inertias as written.
    ``with_mount`` adds the robot's mount as URDF joints (for Pinocchio,
    whose URDF reader makes them JointModelPX ... RZ; MuJoCo, which needs
    mass on every moving body, gets it from :func:`_mount_mujoco`).
    """
    root = _read_urdf(robot.urdf)
    for name, joint in _moving(root).items():
        if name in robot.locked:
            _lock(joint, robot.locked[name])
        elif joint.find("mimic") is not None:
            raise FlexbaseError(f"urdf: arm joint {name!r} mimics joint {joint.find('mimic').get('joint')!r}; "
                                "allowed: arm joints that move on their own")
        else:  # limits are ignored: every moving joint gets the same wide ones (urdfdom needs some)
            joint.set("type", "prismatic" if joint.get("type") == "prismatic" else "revolute")
            for old in joint.findall("limit"):
                joint.remove(old)
            ET.SubElement(joint, "limit", lower="-1e9", upper="1e9", effort="1e9", velocity="1e9")
    for link in root.findall("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    if with_mount and robot.mount is not None:
        _prepend_mount(root, robot.mount)
    if mujoco_compiler:
        for el in root.findall("mujoco"):
            root.remove(el)
        extra = ET.SubElement(root, "mujoco")
        ET.SubElement(extra, "compiler", discardvisual="true", fusestatic="false", balanceinertia="false",
                      inertiafromgeom="false", angle="radian")
    return ET.tostring(root, encoding="unicode")


@contextmanager
def _stderr_captured():
    """Send what C++ code (urdfdom) writes to file descriptor 2 into a temporary file; yields a function giving its
    lines."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield lambda: (sink.seek(0), sink.read().decode(errors="replace").splitlines())[1]
        finally:
            os.dup2(saved, 2)
            os.close(saved)


def _joint_kind(model, j: int) -> str:
    """``prismatic`` or ``revolute`` for Pinocchio joint ``j``."""
    return "prismatic" if model.joints[j].shortname().startswith("JointModelP") else "revolute"


def _build(robot: Robot):
    """Pinocchio model of a URDF robot after every check of the built model.

    Returns
    -------
    model : pinocchio.Model
        The k base joints first, then the n arm joints.
    tip : int
        Frame index of the tip.
    arm_root : int
        Joint index of the first arm joint.
    """
    import pinocchio as pin

    path = robot.urdf
    text = urdf_text(robot, with_mount=True)
    with _stderr_captured() as said:
        try:
            model = pin.buildModelFromXML(text)
        except (RuntimeError, ValueError, TypeError) as exc:  # what urdfdom said is read before the capture ends
            parser = next((line.strip() for line in said() if line.strip().startswith("Error:")), "")
            raise FlexbaseError(
                f"urdf: Pinocchio cannot read {path}: {(str(exc).strip().splitlines() or [type(exc).__name__])[0]}"
                + (f" (urdfdom: {parser[6:].strip()})" if parser else "")
            ) from None
    k = robot.k
    for j in range(k + 1, model.njoints):
        mass, principal = model.inertias[j].mass, np.linalg.eigvalsh(model.inertias[j].inertia)
        what = ("a negative mass" if mass < 0 else "zero or missing inertia" if not mass > 0
                else "a negative principal moment of inertia" if principal.min() < 0
                else "a singular inertia matrix (a zero principal moment)" if principal.min() == 0 else None)
        if what:
            raise FlexbaseError(
                f"urdf: the link moved by joint {model.names[j]!r} has {what} (mass {mass:g} kg, principal moments "
                f"{np.round(principal, 12).tolist()} kg m^2); every link moved by an arm joint needs mass > 0 and a "
                "positive-definite inertia"
            )
    eig = np.linalg.eigvalsh(pin.crba(model, model.createData(), np.zeros(model.nq)))
    if not eig[0] > _MIN_MASS_EIGENVALUE_RATIO * eig[-1]:
        mounted = robot.mount is not None
        raise FlexbaseError(
            f"{'mount, ' if mounted else ''}urdf: the mass matrix of {path.name}{' on its mount' if mounted else ''}"
            " at q = 0 is singular or too ill-conditioned to simulate "
            f"(eigenvalues {eig[0]:.3g} to {eig[-1]:.3g} kg or kg m^2): a base joint moves no mass, or the masses, "
            "inertias and distances span too many orders of magnitude; allowed: base joints that carry a body with "
            f"mass and inertia, and a smallest eigenvalue above {_MIN_MASS_EIGENVALUE_RATIO:g} of the largest"
        )
    named = [i for i, f in enumerate(model.frames) if f.name == robot.tip_frame]
    tip = min(named, key=lambda i: model.frames[i].type != pin.FrameType.BODY)  # the link if a joint shares its name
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
            f"allowed: a task of at most {rank} dimensions "
            f"({', '.join(t for t, d in TASKS.items() if d <= rank) or 'none'})"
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
            raise FlexbaseError(
                f"{name}: must be a number or a list of {k} numbers (row {i + 1} of the matrix), got {row!r}"
            )
    return out


def _base_tables(base) -> tuple[tuple, np.ndarray, np.ndarray]:
    """The ``[[base]]`` tables: the base joint names (k,), K_b and D_b (k, k)."""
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
    return (joints, _matrix_rows("stiffness", [b["stiffness"] for b in base], k),
            _matrix_rows("damping", [b["damping"] for b in base], k))


def _mount_table(mount) -> Mount:
    """The ``[mount]`` table as a :class:`~flexbase.robots.model.Mount` (its stiffness and damping are read by the
    caller)."""
    if not isinstance(mount, dict):
        raise FlexbaseError("mount: must be a [mount] table")
    for key in mount:
        if key not in _MOUNT_KEYS:
            raise FlexbaseError(f"mount.{key}: unknown key; allowed: {', '.join(_MOUNT_KEYS)}")
    for key in _MOUNT_REQUIRED:
        if key not in mount:
            raise FlexbaseError(f"mount.{key}: required key is missing")
    return Mount(
        axes=mount["axes"], mass=mount["mass"], inertia=mount["inertia"], origin=mount.get("origin", np.zeros(6))
    )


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
    root = _read_urdf(urdf)
    on_path = _path_joints(root, tip_frame, urdf.name)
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
        moving = list(_moving(root))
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
        locked=_lock_values(root, on_path, lock, urdf.name),
    )
    model, tip, _ = urdf_model(robot)
    _check_task_rank(model, tip, robot.k, robot.task)
    return robot


def _preset_with_base(path: Path, data: dict) -> Robot:
    """A preset with its base's K_b and D_b given by ``[[base]]`` tables (``stiffness``, ``damping``; the form
    ``flexbase identify --out`` writes for a preset)::

        preset = "paper-3r"
        [[base]]
        stiffness = [512.0]     # a number (diagonal) or this direction's row of K_b
        damping = [1.1]
    """
    from dataclasses import replace

    from .model import PRESETS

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
        for key in ("stiffness", "damping"):
            if key not in b:
                raise FlexbaseError(f"base[{i}].{key}: required key is missing")
        for key in b:
            if key not in ("stiffness", "damping"):
                raise FlexbaseError(f"base[{i}].{key}: unknown key; allowed: stiffness, damping")
    return replace(
        robot,
        name=str(path.resolve()),
        K_b=_matrix_rows("stiffness", [b["stiffness"] for b in base], robot.k),
        D_b=_matrix_rows("damping", [b["damping"] for b in base], robot.k),
    )


#: Each robot's parsed model (robots are immutable; the key is the object, so a new robot parses again).
_MODELS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def urdf_model(robot: Robot):
    """Pinocchio model of a URDF robot: ``(pin.Model, tip frame index, arm root joint index)``.

    The URDF is parsed once per robot object; every call returns its own copy of the model.
    """
    import pinocchio as pin

    if robot not in _MODELS:
        _MODELS[robot] = _build(robot)
    model, tip, root = _MODELS[robot]
    return pin.Model(model), tip, root


def prismatic_mask(robot: Robot) -> np.ndarray:
    """Which base directions are translations, (k,) bool (planar chains: all)."""
    if robot.planar is not None:
        return np.ones(robot.k, dtype=bool)
    model = urdf_model(robot)[0]
    return np.array([_joint_kind(model, j) == "prismatic" for j in range(1, robot.k + 1)])


def _mount_mujoco(arm, mount: Mount):
    """A MuJoCo spec of ``mount`` with the spec ``arm`` (of the normalised URDF) attached to its platform.

    MuJoCo applies the joints of one body in order, each along or about its
    axis of the frame left by the previous one: the platform body carries all
    k mount joints, the chain of k links (massless but the last) Pinocchio reads from :func:`urdf_text`.
    """
    import mujoco
    import pinocchio as pin

    host = mujoco.MjSpec()
    origin = _pose(mount.origin)
    quat = pin.Quaternion(origin.rotation)
    inertia = mount.inertia
    platform = host.worldbody.add_body(name=PLATFORM, pos=origin.translation, quat=[quat.w, quat.x, quat.y, quat.z],
                                       mass=mount.mass, ipos=[0.0, 0.0, 0.0], explicitinertial=True,
                                       fullinertia=[inertia[0, 0], inertia[1, 1], inertia[2, 2],
                                                    inertia[0, 1], inertia[0, 2], inertia[1, 2]])
    for axis, name in zip(mount.axes, mount.joints):
        kind, direction = MOUNT_AXES[axis]
        platform.add_joint(name=name, axis=direction,
                           type=mujoco.mjtJoint.mjJNT_SLIDE if kind == "prismatic" else mujoco.mjtJoint.mjJNT_HINGE)
    prefix = "urdf:"  # MuJoCo warns about (and logs to a file) an empty one; the URDF's names are restored below
    host.attach(arm, frame=platform.add_frame(), prefix=prefix)
    for element in (*host.bodies, *host.joints):
        element.name = element.name.removeprefix(prefix)
    return host


def urdf_mujoco(robot: Robot, timestep: float):
    """The MuJoCo model of a URDF robot, integrating at ``timestep`` [s] by RK4.

    Built from the same normalised URDF (:func:`urdf_text`) on the same
    mount (:func:`_mount_mujoco`); the base joints get their springs
    (``stiffness``, ``springref = 0``) and dampers, the arm joints their
    damping, joint limits, friction, armature and contacts are off, and a
    site named like the tip frame marks the tip (on the link that carries
    it, at the frame's placement).  K_b and D_b must be diagonal (checked by
    :func:`flexbase.plants.mujoco_plant.build_mujoco`).
    """
    import mujoco
    import pinocchio as pin

    model, tip, _ = urdf_model(robot)
    spec = mujoco.MjSpec.from_string(urdf_text(robot, mujoco_compiler=True))
    if robot.mount is not None:
        spec = _mount_mujoco(spec, robot.mount)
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
    try:
        return spec.compile()
    except ValueError as exc:
        raise FlexbaseError(f"plant: MuJoCo cannot build {robot.urdf.name}: {str(exc).splitlines()[0]} "
                            "(MuJoCo needs mass on every moving body; allowed: declare the base with [mount], "
                            "or plant = pinocchio)") from None


#: Seeded arm configurations whose forward kinematics :func:`reach_of` samples, the seed, and how many of the
#: farthest are refined by a local maximisation.
REACH_SAMPLES = 1000
REACH_SEED = 0
REACH_REFINED = 2
#: Outer reach per robot kinematics (normalised URDF, tip, joint limits): computed once per process.
_REACHES: dict[tuple, float] = {}


def reach_of(robot: Robot) -> tuple[np.ndarray, float, float]:
    """Centre (3,) [m], inner and outer reach of the tip [m] around the first arm joint, base undeflected.

    Planar chains: the exact annulus around joint 1.  URDF robots: the
    first arm joint's position with the base at zero, inner reach 0 and
    outer reach the largest distance of the tip from it over the arm's
    joint ranges (:func:`joint_limits`; ``-pi, pi`` where unlimited), from
    the forward kinematics of :data:`REACH_SAMPLES` seeded configurations,
    the :data:`REACH_REFINED` farthest refined by L-BFGS-B within the ranges,
    and never above the sum of the joint-to-joint offsets from the first arm
    joint to the tip (the triangle inequality's bound).  Infinite if an arm
    joint is prismatic.  A lower bound of the true reach (the refined
    maximum is local), close to it (a straight arm is found from many
    samples).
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
    limits = joint_limits(robot)
    key = (urdf_text(robot, with_mount=True), robot.tip_frame, limits.tobytes())
    if key not in _REACHES:
        _REACHES[key] = _sampled_reach(model, tip, robot.k, centre, limits)
    return centre, 0.0, _REACHES[key]


def _sampled_reach(model, tip: int, k: int, centre: np.ndarray, limits: np.ndarray) -> float:
    """The outer reach of :func:`reach_of` [m]: sampled and refined distance of the tip from ``centre``, arm joints
    within ``limits`` (n, 2), the base (the first ``k`` joints) at zero."""
    import pinocchio as pin
    from scipy.optimize import minimize

    data = model.createData()
    lo = np.where(np.isfinite(limits[:, 0]), limits[:, 0], -np.pi)
    hi = np.where(np.isfinite(limits[:, 1]), limits[:, 1], np.pi)

    def negative_square(q):
        """-|tip - centre|^2 [m^2] and its gradient (n,) at arm joints ``q``."""
        J = pin.computeFrameJacobian(model, data, np.concatenate([np.zeros(k), q]), tip, pin.LOCAL_WORLD_ALIGNED)
        e = data.oMf[tip].translation - centre
        return -float(e @ e), -2.0 * J[:3, k:].T @ e

    samples = np.random.default_rng(REACH_SEED).uniform(lo, hi, (REACH_SAMPLES, len(lo)))
    squares = np.array([-negative_square(q)[0] for q in samples])
    for q in samples[np.argsort(squares)[-REACH_REFINED:]]:
        found = minimize(negative_square, q, jac=True, method="L-BFGS-B", bounds=list(zip(lo, hi)))
        squares = np.append(squares, -found.fun)
    offsets = [np.linalg.norm(model.jointPlacements[j].translation) for j in range(k + 2, model.njoints)]
    bound = float(sum(offsets) + np.linalg.norm(model.frames[tip].placement.translation))
    return min(float(np.sqrt(squares.max())), bound)


def joint_limits(robot: Robot) -> np.ndarray:
    """The arm joints' own position limits (n, 2) [rad or m], as the URDF gives them (before :func:`urdf_text`
    widens them).

    ``-inf, inf`` for a joint without finite limits: a ``continuous`` joint,
    a ``<limit>`` without ``lower < upper`` (URDF's default 0, 0), every joint
    of a planar chain.
    """
    limits = np.full((robot.n, 2), [-np.inf, np.inf])
    if robot.planar is not None:
        return limits
    root = _read_urdf(robot.urdf)
    moving = _moving(root)
    arm = [name for name in _path_joints(root, robot.tip_frame, str(robot.urdf)) if name not in robot.base_joints]
    for j, name in enumerate(arm):
        lo, hi = _limits(moving[name])
        if lo < hi:
            limits[j] = lo, hi
    return limits
