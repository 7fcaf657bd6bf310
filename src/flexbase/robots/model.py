"""Robot descriptions: the frozen parameters objects and the presets.

A robot is an arm of ``n`` actuated joints on a base that deflects elastically
in ``k`` directions (passive joints with stiffness ``K_b`` and damping
``D_b``); the arm joints have viscous damping ``D_m``.  Two kinds of
description exist:

* a :class:`PlanarChain` -- a planar serial arm of revolute joints about z on a
  base that translates in the x-y plane.  ``paper-3r`` is one.  Its dynamics
  have a compiled fast path that the tests hold equal to Pinocchio.
* a URDF file plus its tip frame and either the names of its base joints
  (SPEC section 6, ``[[base]]``) or a declared elastic mount generated under
  its root link (SPEC section 7, ``[mount]``, a :class:`Mount`).

:func:`flexbase.robots.schema.load_robot` makes either from a name or a robot TOML.
All quantities are SI: m, kg, kg m^2, N/m, N s/m, N m s/rad.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import FlexbaseError
from ..values import as_float_array, check_finite_positive, choice, inertia_matrix, per_axis, scalar, square_matrix

TASKS = {"position-2d": 2, "position-3d": 3, "pose": 6}
#: Mount axes (SPEC section 7): name -> (joint kind, unit axis in the frame left by the previous mount joint).
MOUNT_AXES = {
    "x": ("prismatic", (1.0, 0.0, 0.0)),
    "y": ("prismatic", (0.0, 1.0, 0.0)),
    "z": ("prismatic", (0.0, 0.0, 1.0)),
    "rx": ("revolute", (1.0, 0.0, 0.0)),
    "ry": ("revolute", (0.0, 1.0, 0.0)),
    "rz": ("revolute", (0.0, 0.0, 1.0)),
}

#: Name of the generated mount's platform (a link of the normalised URDF, a MuJoCo body).
PLATFORM = "mount_platform"


@dataclass(frozen=True, eq=False)
class PlanarChain:
    """A planar arm of revolute z joints on a base translating in the x-y plane.

    Joint 1 sits at the base body's origin; joint i+1 at distance
    ``link_lengths[i]`` along link i; the tip at the far end of the last link.

    Attributes
    ----------
    base_axes : ndarray, shape (k, 2)
        Unit directions (inertial x-y) of the base's prismatic deflections.
    base_mass : float
        Mass of the base body [kg].
    link_lengths, link_masses, link_com, link_inertia : ndarray, shape (n,)
        Length [m], mass [kg], centre-of-mass distance from the link's joint
        along the link [m], and inertia about the centre of mass about z
        [kg m^2], per link.
    """

    base_axes: np.ndarray
    base_mass: float
    link_lengths: np.ndarray
    link_masses: np.ndarray
    link_com: np.ndarray
    link_inertia: np.ndarray

    def __post_init__(self):
        axes = as_float_array("base.axes", self.base_axes)
        if axes.ndim != 2 or axes.shape[1] != 2 or not 1 <= axes.shape[0] <= 2:
            raise FlexbaseError("base.axes: must be 1 or 2 directions of 2 values each (planar base)")
        norms = np.linalg.norm(axes, axis=1)
        if np.any(norms < 1e-9):
            raise FlexbaseError("base.axes: a direction has zero length")
        axes = axes / norms[:, None]
        if axes.shape[0] == 2 and abs(np.linalg.det(axes)) < 1e-6:
            raise FlexbaseError("base.axes: the two directions are parallel")
        object.__setattr__(self, "base_axes", axes)
        object.__setattr__(
            self, "base_mass", float(check_finite_positive("base.mass", scalar("base.mass", self.base_mass)))
        )
        lengths = check_finite_positive("links.lengths", self.link_lengths)
        n = lengths.size
        if lengths.ndim != 1 or n < 2:
            raise FlexbaseError("links.lengths: must list at least 2 links")
        object.__setattr__(self, "link_lengths", lengths)
        object.__setattr__(
            self, "link_masses", check_finite_positive("links.masses", per_axis("links.masses", self.link_masses, n))
        )
        com = check_finite_positive("links.com", per_axis("links.com", self.link_com, n), allow_zero=True)
        if np.any(com > lengths):
            raise FlexbaseError("links.com: each centre of mass must lie on its link (0 <= com <= length)")
        object.__setattr__(self, "link_com", com)
        object.__setattr__(
            self,
            "link_inertia",
            check_finite_positive("links.inertia", per_axis("links.inertia", self.link_inertia, n)),
        )


@dataclass(frozen=True, eq=False)
class Mount:
    """A declared elastic mount (SPEC section 7): k joints from the world to a platform that carries the URDF root link.

    The joints are the axes in order, each a prismatic or revolute joint
    along or about its axis of the frame left by the previous one; the first
    starts at ``origin``.  Only the platform, the body of the last joint, has
    mass.  The springs and dampers are the robot's ``K_b`` and ``D_b``.

    Attributes
    ----------
    axes : tuple of str
        1 to 6 distinct names of :data:`MOUNT_AXES` (``x y z`` translations, ``rx ry rz`` rotations).
    mass : float
        Platform mass [kg].
    inertia : ndarray, shape (3, 3)
        Platform inertia about its origin [kg m^2] (given as 3 principal values or a 3x3 matrix).
    origin : ndarray, shape (6,)
        Rest pose of the mount in the world: x y z [m], roll pitch yaw [rad] (URDF ``rpy``).
    """

    axes: tuple
    mass: float
    inertia: np.ndarray
    origin: np.ndarray = field(default_factory=lambda: np.zeros(6))

    def __post_init__(self):
        axes = self.axes
        if not isinstance(axes, (list, tuple)) or not 1 <= len(axes) <= 6 or not all(isinstance(a, str) for a in axes):
            raise FlexbaseError(
                f"mount.axes: must be a list of 1 to 6 axis names, got {axes!r}; allowed: {', '.join(MOUNT_AXES)}"
            )
        for a in axes:
            if a not in MOUNT_AXES:
                raise FlexbaseError(f"mount.axes: unknown axis {a!r}; allowed: {', '.join(MOUNT_AXES)}")
        if len(set(axes)) != len(axes):
            raise FlexbaseError(f"mount.axes: each axis may appear once, got {list(axes)}")
        object.__setattr__(self, "axes", tuple(axes))
        object.__setattr__(self, "mass", float(check_finite_positive("mount.mass", scalar("mount.mass", self.mass))))
        object.__setattr__(self, "inertia", inertia_matrix("mount.inertia", self.inertia))
        object.__setattr__(self, "origin", as_float_array("mount.origin", self.origin, 6))

    @property
    def joints(self) -> tuple:
        """Names of the generated mount joints, ``mount_<axis>``, in order."""
        return tuple(f"mount_{a}" for a in self.axes)

    @property
    def prismatic(self) -> np.ndarray:
        """Which mount axes are translations, (k,) bool."""
        return np.array([MOUNT_AXES[a][0] == "prismatic" for a in self.axes])


@dataclass(frozen=True, eq=False)
class Robot:
    """A redundant arm on an elastic base.

    Attributes
    ----------
    name : str
        Preset name or file path the robot came from.
    k, n, m : int
        Base deflection directions, arm joints, task dimension.
    task : str
        ``position-2d``, ``position-3d`` or ``pose``.
    K_b, D_b : ndarray, shape (k, k)
        Base stiffness [N/m or N m/rad] and damping [N s/m or N m s/rad].
    D_m : ndarray, shape (n,)
        Arm joint damping (diagonal) [N m s/rad].
    gravity : ndarray, shape (3,)
        Gravity [m/s^2]; zero for the paper's horizontal plane.
    planar : PlanarChain or None
        The planar chain, when the robot is one.
    urdf : Path or None
        URDF file of a URDF-described robot, as given (unmodified).
    base_joints : tuple of str
        Names of the joints that are the base deflection (URDF robots): URDF
        joints (``[[base]]``) or the generated mount joints (``mount``).
    tip_frame : str
        Name of the tip frame.
    mount : Mount or None
        The declared elastic mount the URDF stands on (SPEC section 7).
    locked : dict
        Moving URDF joints that are neither base nor arm joints, held fixed:
        name -> position [m or rad].
    """

    name: str
    k: int
    n: int
    task: str
    K_b: np.ndarray
    D_b: np.ndarray
    D_m: np.ndarray
    gravity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    planar: PlanarChain | None = None
    urdf: Path | None = None
    base_joints: tuple = ()
    tip_frame: str = "tip"
    mount: Mount | None = None
    locked: dict = field(default_factory=dict)

    def __post_init__(self):
        choice("task", self.task, TASKS)
        table = self.base_table
        object.__setattr__(self, "K_b", square_matrix(f"{table}.stiffness", self.K_b, self.k))
        object.__setattr__(self, "D_b", square_matrix(f"{table}.damping", self.D_b, self.k))
        object.__setattr__(
            self,
            "D_m",
            check_finite_positive("joint_damping", per_axis("joint_damping", self.D_m, self.n), allow_zero=True),
        )
        object.__setattr__(self, "gravity", as_float_array("gravity", self.gravity, 3))
        for label, mat in ((f"{table}.stiffness", self.K_b), (f"{table}.damping", self.D_b)):
            if not np.allclose(mat, mat.T):
                raise FlexbaseError(f"{label}: must be symmetric")
        if np.any(np.linalg.eigvalsh(self.K_b) <= 0):
            raise FlexbaseError(f"{table}.stiffness: must be positive (definite), got " + str(self.K_b.tolist()))
        if np.any(np.linalg.eigvalsh(self.D_b) < 0):
            raise FlexbaseError(
                f"{table}.damping: must be >= 0 (positive semi-definite), got " + str(self.D_b.tolist())
            )
        if self.n <= self.m:
            raise FlexbaseError(
                f"task: {self.task} needs more than {self.m} arm joints for redundancy, the arm has {self.n}"
            )
        if self.planar is not None and self.task != "position-2d":
            raise FlexbaseError("task: a planar chain supports only position-2d")

    @property
    def m(self) -> int:
        """Task dimension: 2 for ``position-2d``, 3 for ``position-3d``, 6 for ``pose``.

        Examples
        --------
        >>> flexbase.load_robot("paper-3r").m
        2
        """
        return TASKS[self.task]

    @property
    def base_table(self) -> str:
        """Where a robot file gives K_b and D_b: ``mount`` (a ``[mount]`` table) or ``base`` (``[[base]]`` tables)."""
        return "base" if self.mount is None else "mount"

    @property
    def nv(self) -> int:
        """Generalized velocities: k base directions then n arm joints."""
        return self.k + self.n

    def reach(self) -> tuple[float, float]:
        """Inner and outer reach of the tip from joint 1 [m] (planar chains only)."""
        lengths = self.planar.link_lengths
        outer = float(lengths.sum())
        inner = max(0.0, float(lengths.max() - (outer - lengths.max())))
        return inner, outer


def paper_3r() -> Robot:
    """The default robot of SPEC section 2: the paper's planar 3R arm on a base deflecting in x."""
    lengths = np.array([0.4, 0.3, 0.2])
    masses = np.array([1.0, 1.0, 0.5])
    chain = PlanarChain(
        base_axes=np.array([[1.0, 0.0]]),
        base_mass=5.0,
        link_lengths=lengths,
        link_masses=masses,
        link_com=lengths / 2,
        link_inertia=masses * lengths**2 / 12,
    )
    return Robot(name="paper-3r", k=1, n=3, task="position-2d", K_b=500.0, D_b=1.0, D_m=0.05, planar=chain)


def planar_4r_xy() -> Robot:
    """A planar 4R arm on a base that deflects in x and y (k = 2), for the k > 1 case."""
    lengths = np.array([0.4, 0.3, 0.25, 0.15])
    masses = np.array([1.0, 0.8, 0.6, 0.3])
    chain = PlanarChain(
        base_axes=np.eye(2),
        base_mass=5.0,
        link_lengths=lengths,
        link_masses=masses,
        link_com=lengths / 2,
        link_inertia=masses * lengths**2 / 12,
    )
    return Robot(name="planar-4r-xy", k=2, n=4, task="position-2d", K_b=[500.0, 800.0], D_b=1.0, D_m=0.05, planar=chain)


PRESETS = {
    "paper-3r": (paper_3r, "The paper's planar 3R arm on a base deflecting along x (SPEC section 2)"),
    "planar-4r-xy": (planar_4r_xy, "A planar 4R arm on a base deflecting in x and y (k = 2)"),
}
