"""A robot's URDF as XML: the file read and checked, its joints, and the normalised URDF both engines read.

:func:`read_urdf` refuses what neither flexbase nor the engines can read:
links and joints need names of their own and must form one tree (one root,
every link reached from it; a link the child of two joints is a closed
chain); every number of an ``<inertial>`` and of a joint's ``<origin>``,
``<axis>`` and ``<limit>`` lower and upper must be finite and at most
:data:`~flexbase.values.MAX_MAGNITUDE` (urdfdom would read a word as 0);
moving joints need a non-zero axis; the file is a regular file of at most
:data:`~flexbase.files.MAX_INPUT_BYTES`.

:func:`urdf_text` is the normalised URDF: locked joints made fixed with
their position folded into the joint origin, ``continuous`` joints read as
unlimited ``revolute`` ones, geometry dropped (meshes are never needed),
joint limits ignored (an arm joint may not mimic another), and a declared
mount (:class:`~flexbase.robots.model.Mount`) added as joints under the root
link.  Anything else is a one-line :class:`~flexbase.errors.FlexbaseError`.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..errors import FlexbaseError
from ..files import read_input
from ..values import MAX_MAGNITUDE, scalar
from .model import MOUNT_AXES, PLATFORM, Mount, Robot

_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")


def read_urdf(path: Path) -> ET.Element:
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


def moving_joints(root: ET.Element) -> dict:
    """The moving joints of a URDF, name -> element, in file order."""
    return {j.get("name"): j for j in root.findall("joint") if j.get("type") != "fixed"}


def path_joints(root: ET.Element, tip_frame: str, file: str) -> list[str]:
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


def lock_values(root: ET.Element, on_path: list[str], lock: dict, file: str) -> dict:
    """Positions [m or rad] of the moving joints off the path: ``[lock]``, else 0, else the limit nearest to 0."""
    moving = moving_joints(root)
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
    mass on every moving body, gets it from :func:`flexbase.plants.mujoco_model.urdf_mujoco`).
    """
    root = read_urdf(robot.urdf)
    for name, joint in moving_joints(root).items():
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
