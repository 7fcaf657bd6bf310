"""A self-contained 3-D replay of a run as one HTML page (``flexbase view``).

The run folder is read as ``flexbase animate`` reads it (robot named in
``summary.json``, columns of ``timeseries.csv``).  The robot is drawn with
three.js (bundled in ``flexbase/data/viewer/three.min.js``, inlined into the
page, so it opens offline):

* URDF robots: each link's ``<visual>`` geometry (boxes, cylinders, spheres,
  and STL, DAE or OBJ meshes), placed and scaled by Pinocchio's visual model;
  the meshes' triangles are read by trimesh (:func:`load_mesh`, not coal 3.0's
  loader: it indexes every sub-mesh of a file node after the first into the
  first one's vertices, which breaks the UR arms' DAE meshes) and embedded as
  vertex arrays.  A mesh path may be ``package://PKG/...`` (looked up in the URDF's
  folder and the folders above it, then in the share folder of the
  ``example-robot-data`` package), ``file://``, absolute, or relative to the
  URDF's folder.  A link whose visuals do not resolve (or that has none) is
  drawn as its equivalent-inertia box: the box of the link's mass with the
  same principal moments, at its centre of mass.  Mass that the model has
  beyond the URDF file's links (a generated mount's platform) is drawn the
  same way, one box per joint, but under the joint's origin (the platform's
  top face at the URDF's root link), not through the robot standing on it.
* Planar chains: one box per link along its length, and the base body.

Link poses come from Pinocchio per shown frame (at most :data:`SHOWN_FPS`
frames per second of simulated time), with the base's motion about its
equilibrium ``xi_eq`` (``base_equilibrium`` in summary.json under gravity,
else 0) multiplied by a shown factor F: ``xi_eq + F (xi - xi_eq)``.  By
default the peak translation is shown as :data:`SHOWN_SHARE` of the reach
(F rounded down to 1, 2, 5, 10, 20, ...; rotations capped as in
``flexbase animate``).  The tip trace and the desired path are drawn as
simulated (not exaggerated).

The page sets ``window.flexbaseView`` (``meshCount``, ``meshFileCount``,
``frameCount``, ``factor``, ``setFrame(i)``, ``frame()``, ``worldPosition(j)``,
``tipPosition()``, and the three.js ``scene``, ``camera``, ``objects`` (one per
shape) and ``render()``) for scripted checks.
"""

from __future__ import annotations

import base64
import io
import json
import xml.etree.ElementTree as ET
from importlib import metadata, resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import FlexbaseError
from ..robots.reach import reach_of
from ..values import as_float_array
from .animate import Scene, check_exaggeration, exaggeration, load_run, run_folder, sample_indices
from .store import check_out, write_text

#: Default exaggeration: the peak base translation is shown as this share of the arm's reach.
SHOWN_SHARE = 0.1
#: Most frames shown per second of simulated time.
SHOWN_FPS = 60.0
#: Mesh files Pinocchio's loader (assimp) reads for the page.
MESH_SUFFIXES = (".stl", ".dae", ".obj")
#: Smallest side of a drawn inertia box, as a share of the arm's reach.
MIN_SIDE_SHARE = 0.02
#: Planar chains: link box thickness and base box side, as shares of the reach.
PLANAR_THICKNESS_SHARE = 0.05
PLANAR_BASE_SHARE = 0.25
#: Colours (RGBA): URDF visuals without a material, inertia boxes of arm links and of base links.
VISUAL_COLOUR = (0.82, 0.82, 0.85, 1.0)
ARM_BOX_COLOUR = (0.93, 0.55, 0.2, 1.0)
BASE_COLOUR = (0.3, 0.65, 0.35, 1.0)


#: COLLADA elements that only carry materials (the URDF gives the colour); a broken reference among them makes
#: pycollada drop the geometry that names it.
_DAE_MATERIALS = ("library_images", "library_effects", "library_materials", "bind_material")


def load_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """The triangles of the mesh file ``path`` (STL, OBJ or COLLADA .dae), read by trimesh, unscaled.

    A DAE file's node transforms are applied (its ``up_axis`` and ``unit`` are
    not, as in coal and ROS's RViz); its materials are ignored.  Vertices at
    the same position are merged.

    Returns
    -------
    vertices : ndarray, shape (V, 3)
        In the mesh file's units (URDF: metres).
    triangles : ndarray, shape (T, 3)
        Vertex indices.

    Raises
    ------
    FlexbaseError
        When the file cannot be read or holds no triangles.
    """
    import trimesh

    kind = path.suffix.lower()[1:]
    try:
        if kind == "dae":
            root = ET.parse(path).getroot()
            for parent in list(root.iter()):
                for child in list(parent):
                    if child.tag.rpartition("}")[2] in _DAE_MATERIALS:
                        parent.remove(child)
            source = io.BytesIO(ET.tostring(root))
        else:
            source = str(path)
        mesh = trimesh.load_mesh(source, file_type=kind, process=False)
    except Exception as exc:  # whatever a reader raises becomes one line naming the file
        why = str(exc).splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise FlexbaseError(
            f"urdf: mesh {path} cannot be read: {why}; allowed: {', '.join(MESH_SUFFIXES)} files with triangles"
        ) from None
    if len(mesh.faces) == 0:
        raise FlexbaseError(f"urdf: mesh {path} holds no triangles; allowed: {', '.join(MESH_SUFFIXES)} files with "
                            "triangles")
    vertices, inverse = np.unique(np.asarray(mesh.vertices, dtype=float), axis=0, return_inverse=True)
    return vertices, inverse.reshape(-1)[np.asarray(mesh.faces)]


def _erd_share() -> Path | None:
    """The ``share`` folder of the installed example-robot-data package (holding ``example-robot-data/robots``)."""
    try:
        share = Path(metadata.distribution("example-robot-data").locate_file("cmeel.prefix/share"))
    except metadata.PackageNotFoundError:
        return None
    return share if share.is_dir() else None


def resolve_mesh(filename: str, urdf: Path) -> Path | None:
    """The file a URDF mesh ``filename`` names, or None if it is not found.

    ``package://PKG/REST`` is looked for as ``A/REST`` for a folder ``A``
    named ``PKG`` among the URDF's folder and those above it, as
    ``A/PKG/REST`` for any of those folders, then in example-robot-data's
    share folder; ``file://PATH`` and absolute paths as given; other paths
    relative to the URDF's folder.
    """
    folder = urdf.resolve().parent
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://"):].partition("/")
        ancestors = [folder, *folder.parents]
        candidates = [a / rest for a in ancestors if a.name == package] + [a / package / rest for a in ancestors]
        share = _erd_share()
        if share is not None:
            candidates.append(share / package / rest)
    elif filename.startswith("file://"):
        candidates = [Path(filename[len("file://"):])]
    else:
        candidates = [folder / filename]
    return next((c for c in candidates if c.is_file()), None)


def _visual_urdf(root: ET.Element, urdf: Path) -> tuple[str, set[str], list[str]]:
    """The text of the URDF ``root`` (read from file ``urdf``; changed in place) with every visual mesh path
    resolved, and visuals that cannot be drawn dropped.

    Returns
    -------
    text : str
    drawn : set of str
        Links that keep at least one visual.
    unresolved : list of str
        Mesh file names that did not resolve (their links fall back to inertia boxes).
    """
    unresolved, drawn = [], set()
    for link in root.findall("link"):
        for visual in link.findall("visual"):
            mesh = visual.find("geometry/mesh")
            path = None if mesh is None else resolve_mesh(mesh.get("filename", ""), urdf)
            if mesh is not None and (path is None or path.suffix.lower() not in MESH_SUFFIXES):
                unresolved.append(mesh.get("filename", ""))
                link.remove(visual)
                continue
            if mesh is not None:
                mesh.set("filename", str(path))
            drawn.add(link.get("name"))
    return ET.tostring(root, encoding="unicode"), drawn, unresolved


def _link_inertias(root: ET.Element) -> dict[str, tuple[float, pin.SE3, np.ndarray]]:
    """Per link of the URDF ``root`` with a mass: (mass [kg], placement of the inertial frame in the link,
    3x3 inertia [kg m^2])."""
    out = {}
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None or inertial.find("mass") is None:
            continue
        mass = float(inertial.find("mass").get("value", 0))
        origin = inertial.find("origin")
        xyz, rpy = (
            np.array(("0 0 0" if origin is None else origin.get(key, "0 0 0")).split(), float) for key in ("xyz", "rpy")
        )
        el = inertial.find("inertia")
        i = {key: 0.0 if el is None else float(el.get(key, 0)) for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        inertia = np.array(
            [[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]], [i["ixz"], i["iyz"], i["izz"]]]
        )
        if mass > 0:
            out[link.get("name")] = (mass, pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz), inertia)
    return out


def inertia_box(mass: float, inertia: np.ndarray, min_side: float) -> tuple[np.ndarray, np.ndarray]:
    """The homogeneous box of ``mass`` [kg] with the principal moments of ``inertia`` (3, 3) [kg m^2].

    Returns
    -------
    sides : ndarray, shape (3,)
        Side lengths [m] along the principal axes, each at least ``min_side``
        (inertias that no box has, or tiny ones, are clamped).
    axes : ndarray, shape (3, 3)
        Principal axes as columns (a rotation matrix).
    """
    moments, axes = np.linalg.eigh(inertia)
    if np.linalg.det(axes) < 0:
        axes[:, 0] *= -1
    # a box: I_x = m (b^2 + c^2) / 12, ...  =>  a^2 = 6 (I_y + I_z - I_x) / m
    squares = 6.0 * (moments.sum() - 2.0 * moments) / mass
    return np.maximum(np.sqrt(np.clip(squares, 0.0, None)), min_side), axes


def _add(gmodel: pin.GeometryModel, name: str, joint: int, placement: pin.SE3, shape, colour) -> None:
    """Add ``shape`` at ``placement`` in joint ``joint``'s frame (not ``addGeometryObject(obj, model)``: with no
    parent frame given, Pinocchio 4.1 indexes the model's frames out of range there)."""
    obj = pin.GeometryObject(name, joint, placement, shape)
    obj.meshColor = np.array(colour)
    gmodel.addGeometryObject(obj)


def robot_geometry(robot, pm, reach: float) -> tuple[pin.GeometryModel, list[str]]:
    """The visual geometry of a robot, attached to the joints of ``pm.model``.

    Parameters
    ----------
    robot : Robot
    pm : PinocchioModel
    reach : float
        The arm's outer reach [m]: sizes of the planar boxes and the smallest inertia box side.

    Returns
    -------
    gmodel : pinocchio.GeometryModel
    unresolved : list of str
        URDF mesh file names that did not resolve.
    """
    import coal

    model = pm.model
    if robot.planar is not None:
        gmodel = pin.GeometryModel()
        chain = robot.planar
        side = PLANAR_BASE_SHARE * reach
        _add(gmodel, "base", robot.k, pin.SE3.Identity(), coal.Box(side, side, 0.2 * side), BASE_COLOUR)
        thick = PLANAR_THICKNESS_SHARE * reach
        for i, length in enumerate(chain.link_lengths):
            centre = pin.SE3(np.eye(3), np.array([length / 2, 0.0, 0.0]))
            _add(gmodel, f"link_{i + 1}", robot.k + 1 + i, centre, coal.Box(length, thick, thick), ARM_BOX_COLOUR)
        return gmodel, []
    root = ET.parse(robot.urdf).getroot()  # already checked by load_robot
    inertias = _link_inertias(root)
    text, drawn, unresolved = _visual_urdf(root, robot.urdf)
    try:
        gmodel = pin.buildGeomFromUrdfString(model, text, pin.GeometryType.VISUAL)
    except (RuntimeError, ValueError) as exc:
        raise FlexbaseError(
            f"urdf: the visual geometry of {robot.urdf.name} cannot be read: {str(exc).splitlines()[0]}; "
            f"allowed: boxes, cylinders, spheres and {', '.join(MESH_SUFFIXES)} meshes"
        ) from None
    for obj in gmodel.geometryObjects:
        if not obj.overrideMaterial:
            obj.meshColor = np.array(VISUAL_COLOUR)
    frames = {f.name: f for f in model.frames if f.type == pin.FrameType.BODY}
    in_file = [pin.Inertia.Zero() for _ in range(model.njoints)]  # per joint: its links that the URDF file holds

    def box(name: str, joint: int, inertia: pin.Inertia, below: bool = False) -> None:
        """The equivalent box of ``inertia`` (in joint ``joint``'s frame): at its centre of mass, or with its top face
        at the joint's origin (``below``)."""
        sides, axes = inertia_box(inertia.mass, inertia.inertia, MIN_SIDE_SHARE * reach)
        colour = BASE_COLOUR if joint <= robot.k else ARM_BOX_COLOUR
        centre = inertia.lever.copy()
        if below:  # half the box's height along the joint's z: sum over its axes of |z component| x side / 2
            centre[2] = -0.5 * float(np.abs(axes[2]) @ sides)
        _add(gmodel, name, joint, pin.SE3(axes, centre), coal.Box(*sides), colour)

    for name, (mass, inertial, inertia) in inertias.items():
        if name not in frames:
            continue
        frame = frames[name]
        link = (frame.placement * inertial).act(pin.Inertia(mass, np.zeros(3), inertia))
        in_file[frame.parentJoint] += link
        if name not in drawn:
            box(f"{name}_inertia", frame.parentJoint, link)
    for j in range(1, model.njoints):  # bodies the model has beyond the URDF file's links (e.g. a generated mount)
        rest = model.inertias[j] - in_file[j]
        if rest.mass > 1e-9 * model.inertias[j].mass:
            box(f"{model.names[j]}_body", j, rest, below=True)
    return gmodel, unresolved


def _b64(array, dtype) -> str:
    return base64.b64encode(np.ascontiguousarray(array, dtype=dtype).tobytes()).decode("ascii")


def _shape(obj: pin.GeometryObject) -> dict:
    """One geometry object as the page draws it (sizes [m], in the object's own frame)."""
    import coal

    geo = obj.geometry
    out = {"name": obj.name, "color": [float(c) for c in obj.meshColor], "file": None}
    if isinstance(geo, coal.Box):
        out.update(kind="box", size=(2 * geo.halfSide).tolist())
    elif isinstance(geo, coal.Cylinder):
        out.update(kind="cylinder", radius=float(geo.radius), length=float(2 * geo.halfLength))
    elif isinstance(geo, coal.Sphere):
        out.update(kind="ellipsoid", radii=[float(geo.radius)] * 3)
    elif isinstance(geo, coal.Ellipsoid):
        out.update(kind="ellipsoid", radii=geo.radii.tolist())
    elif isinstance(geo, coal.BVHModelBase):  # the file read again (see load_mesh), scaled as Pinocchio scaled it
        vertices, triangles = load_mesh(Path(obj.meshPath))
        out.update(kind="mesh", file=Path(obj.meshPath).name, vertices=_b64(vertices * obj.meshScale, "<f4"),
                   triangles=_b64(triangles, "<u4"))
    else:
        raise FlexbaseError(
            f"urdf: visual {obj.name!r} has a {type(geo).__name__} shape; allowed: box, cylinder, sphere, mesh"
        )
    return out


def view_data(folder: str | Path, exaggerate: float | None = None) -> dict:
    """What the page shows of the run in ``folder``.

    Parameters
    ----------
    folder : path
        A folder written by ``flexbase run``.
    exaggerate : float, optional
        Factor the base deflection is multiplied by (default: chosen so that it is visible).

    Returns
    -------
    data : dict
        ``title``, ``robot`` (preset or TOML file name), ``factor``, ``equilibrium`` (k,), ``t`` (F,) [s], ``shapes``
        (G dicts),
        ``poses`` (base64 float32, (F, G, 7): position [m] and quaternion x y z w per shape), ``tipShown`` (F, 3) [m]
        (the tip of the
        drawn, exaggerated arm), ``tip`` and ``tipDesired`` (F, 3) [m] as simulated, ``unresolved`` (the mesh
        file names that did not resolve).
    """
    robot, cols, summary = load_run(folder)
    scene = Scene(robot, cols)
    rest = as_float_array(
        "RESULT_DIR: summary.json base_equilibrium", summary.get("base_equilibrium", np.zeros(robot.k)), robot.k
    )
    factor = (exaggeration(scene.xi - rest, robot, SHOWN_SHARE) if exaggerate is None
              else check_exaggeration(exaggerate, scene.xi - rest, robot))
    reach = reach_of(robot)[2]
    reach = reach if np.isfinite(reach) else 1.0
    pm = scene.pm
    gmodel, unresolved = robot_geometry(robot, pm, reach)
    gdata = gmodel.createData()
    frames = sample_indices(scene.t, SHOWN_FPS)
    poses = np.zeros((len(frames), gmodel.ngeoms, 7))
    tip_shown = np.zeros((len(frames), 3))
    for row, i in enumerate(frames):
        pin.framesForwardKinematics(
            pm.model, pm.data, np.concatenate([rest + factor * (scene.xi[i] - rest), scene.q[i]])
        )
        pin.updateGeometryPlacements(pm.model, pm.data, gmodel, gdata)
        for g, placement in enumerate(gdata.oMg):
            poses[row, g] = pin.SE3ToXYZQUAT(placement)
        tip_shown[row] = pm.data.oMf[pm.tip_id].translation

    def xyz(points):
        return np.pad(points[frames], ((0, 0), (0, 3 - points.shape[1]))).round(7).tolist()

    data = {
        "title": f"{summary.get('scenario')} - {summary.get('controller')} - {summary.get('plant')}",
        "robot": Path(robot.name).name,
        "factor": factor,
        "equilibrium": rest.tolist(),
        "t": scene.t[frames].round(7).tolist(),
        "shapes": [_shape(obj) for obj in gmodel.geometryObjects],
        "poses": _b64(poses, "<f4"),
        "tipShown": tip_shown.round(7).tolist(),
        "tip": xyz(scene.tip),
        "tipDesired": xyz(scene.tip_des),
        "unresolved": unresolved,
    }
    return data


def write_view(folder: str | Path, out: str | Path | None = None, exaggerate: float | None = None) -> tuple[Path, dict]:
    """Write the HTML replay of the run in ``folder`` to ``out`` (default ``folder/view.html``).

    Returns
    -------
    path : Path
    data : dict
        As :func:`view_data` returns it.
    """
    out = check_out(run_folder(folder) / "view.html" if out is None else out, "file", (".html",), "the page")
    data = view_data(folder, exaggerate)
    viewer = resources.files("flexbase") / "data" / "viewer"
    page = (viewer / "view.html").read_text()
    page = page.replace("FLEXBASE_TITLE", data["title"].replace("&", "&amp;").replace("<", "&lt;"))
    page = page.replace("/*FLEXBASE_THREE*/", (viewer / "three.min.js").read_text())
    page = page.replace("/*FLEXBASE_DATA*/", json.dumps(data).replace("</", "<\\/"))
    write_text(out, page)
    return out, data
