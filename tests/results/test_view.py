"""flexbase view: the HTML replay opened in headless Chromium (selenium + Debian's chromedriver; `make browser`).

Checked against references outside the page: the tip of the drawn arm (base deflection not exaggerated) against
the simulation's logged tip, mesh poses against Pinocchio's frame placements, the planar base against F xi, the
mesh files against the URDF; plus no console errors, no network request, slider and play, a non-blank screenshot,
and one-line errors for bad input.
"""

import base64
import json
import os
import shutil
import struct
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from PIL import Image

from flexbase import cli
from flexbase.dynamics.pinocchio import build_pinocchio
from flexbase.files import shipped_files
from flexbase.loop.scenario import load_scenario
from flexbase.loop.simulate import simulate
from flexbase.results.animate import load_run
from flexbase.results.io import write_run
from flexbase.results.view import (
    SHOWN_FPS,
    SHOWN_SHARE,
    inertia_box,
    load_mesh,
    resolve_mesh,
    robot_geometry,
    write_view,
)
from flexbase.robots.reach import reach_of
from flexbase.robots.schema import load_robot

#: Browsers the test can drive (the first found on PATH), and their drivers.
BROWSERS, DRIVERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"), ("chromedriver",)
FLEX7 = Path(str(shipped_files("robots")["flex7"]))
BACKGROUND = np.array([244, 245, 247])  # the page's background colour (view.html)


def _run(tmp_path_factory, scenario, name):
    out = tmp_path_factory.mktemp(name)
    result = simulate(scenario, compiled=False)
    assert result.completed, result.message
    write_run(result, out, plots=False)
    return out


@pytest.fixture(scope="module")
def flex7_run(tmp_path_factory):
    """A short spatial run (0.8 s path, 0.1 s settle)."""
    return _run(tmp_path_factory, load_scenario("flex7-line").replace(duration=0.8, settle=0.1), "flex7")


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    """A short planar run of paper-3r."""
    return _run(tmp_path_factory, load_scenario("paper-slow").replace(duration=0.8, settle=0.1), "paper")


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    """Headless Chromium driven by the system chromedriver, console log kept."""
    chromium = next(filter(None, map(shutil.which, BROWSERS)), None)
    chromedriver = next(filter(None, map(shutil.which, DRIVERS)), None)
    if not (chromium and chromedriver):
        missing = "headless Chromium or Chrome and its chromedriver are not installed: `make browser` installs them"
        if os.environ.get("FLEXBASE_REQUIRE_BROWSER"):  # CI: the browser tests must run
            pytest.fail(missing)
        pytest.skip(missing)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for flag in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--enable-unsafe-swiftshader",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--disable-dev-shm-usage",
        "--window-size=1000,700",
        f"--user-data-dir={tmp_path_factory.mktemp('chromium')}",
    ):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(chromedriver), options=options)
    yield driver
    driver.quit()


def _open(driver, page: Path) -> dict:
    """Load ``page``; return window.flexbaseView's plain values, after checking the console and the network."""
    driver.get(page.resolve().as_uri())
    view = driver.execute_script("const v = window.flexbaseView; return v && {meshCount: v.meshCount, "
                                 "meshFileCount: v.meshFileCount, frameCount: v.frameCount, factor: v.factor, "
                                 "names: v.shapeNames, unresolved: v.unresolved};")
    log = driver.get_log("browser")
    # no error, and no warning but the software GL driver's own ("GPU stall due to ReadPixels")
    assert not [e for e in log if e["level"] == "SEVERE" or (e["level"] == "WARNING" and e["source"] != "rendering")], (
        log
    )
    assert view is not None, "the page did not set window.flexbaseView"
    assert driver.execute_script("return performance.getEntriesByType('resource').length") == 0  # nothing fetched
    return view


def _set(driver, i: int) -> tuple[float, list]:
    return driver.execute_script(
        f"flexbaseView.setFrame({i}); return [flexbaseView.time(), flexbaseView.tipPosition()];"
    )


def _row(cols, t: float) -> int:
    i = int(np.argmin(np.abs(cols["t"] - t)))
    assert abs(cols["t"][i] - t) < 1e-6
    return i


def test_flex7_page_follows_the_run(flex7_run, browser, tmp_path):
    page, _ = write_view(flex7_run, tmp_path / "flex7.html", exaggerate=1.0)
    view = _open(browser, page)
    urdf = ET.parse(FLEX7.parent / "flex7.urdf").getroot()
    visual = [link.get("name") for link in urdf.findall("link") if link.find("visual") is not None]
    massive = [
        link.get("name")
        for link in urdf.findall("link")
        if link.find("inertial") is not None and link.get("name") not in visual
    ]
    assert view["meshCount"] == len(visual) + len(massive) == len(view["names"])  # every link drawn once
    assert view["meshFileCount"] == 0  # flex7's visuals are cylinders
    _, cols, _ = load_run(flex7_run)
    t = cols["t"]
    assert view["frameCount"] == int(np.floor((t[-1] - t[0]) * SHOWN_FPS)) + 1  # 60 frames per simulated second
    for i in (0, view["frameCount"] // 2, view["frameCount"] - 1):
        time, tip = _set(browser, i)
        row = _row(cols, time)
        # the drawn arm's tip, base deflection shown as it was, is where the simulation logged it
        assert np.allclose(tip, [cols["tip_x"][row], cols["tip_y"][row], cols["tip_z"][row]], atol=2e-6)


def test_slider_play_and_screenshot(flex7_run, browser, tmp_path):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    page, _ = write_view(flex7_run, tmp_path / "view.html")
    view = _open(browser, page)
    robot, cols, _ = load_run(flex7_run)
    xi = np.column_stack([cols[f"xi_{j + 1}"] for j in range(robot.k)])
    shown = view["factor"] * np.linalg.norm(xi[:, :2], axis=1).max()  # flex7's mount translates in x, y
    assert (
        view["factor"] > 1 and SHOWN_SHARE / 2.5 < shown / reach_of(robot)[2] <= SHOWN_SHARE
    )  # visible, not beyond the share
    assert f"\u00d7 {view['factor']:g}" in browser.find_element(By.ID, "factor").text
    link = view["names"].index("link_7_0")
    before = browser.execute_script(f"return flexbaseView.worldPosition({link})")
    browser.find_element(By.ID, "slider").send_keys(Keys.END)  # a user's key press on the slider
    assert browser.execute_script("return flexbaseView.frame()") == view["frameCount"] - 1
    after = browser.execute_script(f"return flexbaseView.worldPosition({link})")
    assert np.linalg.norm(np.subtract(after, before)) > 0.05  # the arm moved with the slider
    browser.find_element(By.ID, "slider").send_keys(Keys.HOME)
    assert browser.execute_script("return flexbaseView.frame()") == 0
    play = browser.find_element(By.ID, "play")
    play.click()
    seen = set()
    for _ in range(100):  # play runs through the frames and stops at the last (0.9 s of simulated time in real time)
        seen.add(browser.execute_script("return flexbaseView.frame()"))
        if view["frameCount"] - 1 in seen and play.text == "Play":
            break
        time.sleep(0.05)
    last = view["frameCount"] - 1
    assert last in seen and any(0 < f < last for f in seen) and play.text == "Play"
    browser.find_element(By.ID, "slider").send_keys(Keys.PAGE_DOWN * 3)  # back towards the start, mid-motion
    browser.save_screenshot(str(tmp_path / "flex7.png"))
    pixels = np.asarray(Image.open(tmp_path / "flex7.png").convert("RGB")).astype(int)
    drawn = np.abs(pixels - BACKGROUND).sum(axis=2) > 30
    assert drawn.mean() > 0.05  # robot, grid and panels, not a blank page
    orange = (pixels[..., 0] > 180) & (pixels[..., 2] < 120)  # the inertia boxes of the arm links' colour family
    green = (pixels[..., 1] > pixels[..., 0] + 40) & (pixels[..., 1] > pixels[..., 2] + 40)  # the mount
    assert green.mean() > 0.002 and orange.mean() + green.mean() > 0.002


def test_planar_base_is_drawn_exaggerated(paper_run, browser, tmp_path):
    _, cols, _ = load_run(paper_run)
    about = tmp_path / "about"  # the run as if it had an equilibrium xi_eq = 5 mm (summary.json base_equilibrium)
    shutil.copytree(paper_run, about)
    summary = json.loads((about / "summary.json").read_text())
    (about / "summary.json").write_text(json.dumps({**summary, "base_equilibrium": [0.005]}))
    for folder, rest, factor in ((paper_run, 0.0, 1.0), (paper_run, 0.0, 20.0), (about, 0.005, 20.0)):
        page, _ = write_view(folder, tmp_path / f"paper-{factor:g}-{rest:g}.html", exaggerate=factor)
        view = _open(browser, page)
        label = browser.execute_script("return document.getElementById('factor').textContent")
        assert f"\u00d7 {factor:g} " in label and ("equilibrium" in label) == (rest != 0)
        assert view["names"] == ["base", "link_1", "link_2", "link_3"]  # boxes from the link lengths
        for i in (0, view["frameCount"] // 3, view["frameCount"] - 1):
            time, tip = _set(browser, i)
            row = _row(cols, time)
            base = browser.execute_script("return flexbaseView.worldPosition(0)")
            shown = rest + factor * (cols["xi_1"][row] - rest)
            assert np.allclose(base, [shown, 0, 0], atol=2e-6)  # paper-3r's base moves along x
            if factor == 1.0:
                assert np.allclose(tip, [cols["tip_x"][row], cols["tip_y"][row], 0], atol=2e-6)
    assert abs(cols["xi_1"]).max() > 1e-4  # the base did move


def _write_stl(path: Path, vertices: np.ndarray, triangles) -> None:
    with open(path, "wb") as fh:
        fh.write(b"\0" * 80 + struct.pack("<I", len(triangles)))
        fh.writelines(struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *vertices[i]) for i in tri) + b"\0\0"
                      for tri in triangles)


@pytest.fixture(scope="module")
def mesh_robot_run(flex7_run, tmp_path_factory):
    """flex7 with meshes: link_1 a package:// STL (scale 2), link_2 a relative OBJ, link_3 a mesh that does not
    exist; the flex7 run replayed on it."""
    root = tmp_path_factory.mktemp("meshes")
    (root / "meshpkg" / "urdf").mkdir(parents=True)
    (root / "meshpkg" / "meshes").mkdir()
    vertices = np.array([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0], [0, 0, 0.1]])
    triangles = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    _write_stl(root / "meshpkg" / "meshes" / "a.stl", vertices, triangles)
    (root / "meshpkg" / "meshes" / "b.obj").write_text(
        "".join(f"v {x} {y} {z}\n" for x, y, z in vertices)
        + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in triangles)
    )
    tree = ET.parse(FLEX7.parent / "flex7.urdf")
    links = {link.get("name"): link for link in tree.getroot().findall("link")}
    for name, filename, scale in (("link_1", "package://meshpkg/meshes/a.stl", "2 2 2"),
                                  ("link_2", "../meshes/b.obj", "1 1 1"), ("link_3", "package://nope/x.stl", "1 1 1")):
        geometry = links[name].find("visual/geometry")
        geometry.remove(geometry[0])
        ET.SubElement(geometry, "mesh", filename=filename, scale=scale)
    ET.SubElement(ET.SubElement(links["link_1"].find("visual"), "material", name="red"), "color", rgba="1 0 0 1")
    tree.write(root / "meshpkg" / "urdf" / "robot.urdf")
    toml = root / "meshpkg" / "urdf" / "robot.toml"
    toml.write_text(FLEX7.read_text().replace("flex7.urdf", "robot.urdf"))
    run = root / "run"
    shutil.copytree(flex7_run, run)
    summary = json.loads((run / "summary.json").read_text())
    summary["robot"] = str(toml)
    (run / "summary.json").write_text(json.dumps(summary))
    return run, root


def test_meshes_resolve_embed_and_fall_back(mesh_robot_run, browser, tmp_path):
    run, root = mesh_robot_run
    urdf = root / "meshpkg" / "urdf" / "robot.urdf"
    assert resolve_mesh("package://meshpkg/meshes/a.stl", urdf) == root / "meshpkg" / "meshes" / "a.stl"
    assert resolve_mesh("../meshes/b.obj", urdf) == root / "meshpkg" / "urdf" / ".." / "meshes" / "b.obj"
    assert resolve_mesh(f"file://{root}/meshpkg/meshes/b.obj", urdf) is not None
    assert resolve_mesh("package://nope/x.stl", urdf) is None
    page, data = write_view(run, tmp_path / "meshes.html", exaggerate=1.0)
    view = _open(browser, page)
    assert view["meshFileCount"] == 2 and view["unresolved"] == ["package://nope/x.stl"]
    names = view["names"]
    assert "link_3_inertia" in names and "link_3_0" not in names  # the missing mesh: its link's inertia box
    stl, obj = names.index("link_1_0"), names.index("link_2_0")
    assert data["shapes"][stl]["color"] == [1, 0, 0, 1]  # the URDF's material
    assert np.allclose(browser.execute_script(f"return flexbaseView.shapeExtent({stl})"), [0.1, 0.1, 0.2], atol=1e-7)
    assert np.allclose(browser.execute_script(f"return flexbaseView.shapeExtent({obj})"), [0.05, 0.05, 0.1], atol=1e-7)
    robot, cols, _ = load_run(run)
    pm = build_pinocchio(load_robot(str(FLEX7)))  # the mesh-less original: same kinematics
    k, n = robot.k, robot.n
    for i in (0, view["frameCount"] - 1):
        time, _ = _set(browser, i)
        row = _row(cols, time)
        q = np.array([cols[f"xi_{j + 1}"][row] for j in range(k)] + [cols[f"q_{j + 1}"][row] for j in range(n)])
        pin.framesForwardKinematics(pm.model, pm.data, q)
        for shape, link in ((stl, "link_1"), (obj, "link_2")):
            expected = pm.data.oMf[pm.model.getFrameId(link)].translation
            assert np.allclose(
                browser.execute_script(f"return flexbaseView.worldPosition({shape})"), expected, atol=2e-6
            )


def test_real_robot_meshes_from_example_robot_data(browser, tmp_path_factory, tmp_path):
    """panda-mount (Franka Panda of example-robot-data, unmodified, fingers locked, on a generated mount, gravity on):
    its DAE meshes resolve through package://example-robot-data/... and are drawn, the platform as its inertia box,
    the base's motion exaggerated about the equilibrium."""
    scenario = load_scenario("panda-mount-line").replace(duration=0.5, settle=0.1)
    run = _run(tmp_path_factory, scenario, "panda-run")
    page, data = write_view(run, tmp_path / "panda.html")
    view = _open(browser, page)
    meshes = ET.parse(scenario.robot.urdf).getroot().findall("link/visual/geometry/mesh")
    assert view["meshFileCount"] == len(meshes) > 8 and view["unresolved"] == []
    assert {s["file"] for s in data["shapes"] if s["file"]} == {Path(m.get("filename")).name for m in meshes}
    assert view["names"][-1] == f"{scenario.robot.mount.joints[-1]}_body"  # the 12 kg platform
    summary = json.loads((run / "summary.json").read_text())
    assert data["equilibrium"] == summary["base_equilibrium"] and any(summary["base_equilibrium"])
    label = browser.execute_script("return document.getElementById('factor').textContent")
    assert f"\u00d7 {data['factor']:g} about its equilibrium" in label
    browser.save_screenshot(str(tmp_path / "panda.png"))
    pixels = np.asarray(Image.open(tmp_path / "panda.png").convert("RGB")).astype(int)
    grey = (np.abs(pixels - pixels.mean(axis=2, keepdims=True)).max(axis=2) < 12) & (pixels.mean(axis=2) < 225)
    assert grey.mean() > 0.01  # the grey meshes cover a part of the picture


#: A UR5 (example-robot-data, unmodified; its DAE meshes put several parts in one file node) on a generated mount.
UR5_TOML = """urdf = "example-robot-data:ur5"
tip_frame = "tool0"
task = "position-3d"
gravity = [0.0, 0.0, -9.81]
[mount]
axes = ["x", "y", "ry"]
mass = 12.0
inertia = [0.3, 0.3, 0.5]
stiffness = [8000.0, 8000.0, 1500.0]
damping = [5.0, 5.0, 1.0]
"""
UR5_SCENARIO = """robot = "ur5.toml"
controller = "pinv"
settle = 0.05
[initial]
q = [0.0, -1.2, 1.5, -1.8, -1.57, 0.0]
[path]
type = "line"
displacement = [0.02, 0.02, 0.0]
duration = 0.1
"""
#: The page's objects drawn alone into a render target without antialiasing, each pixel the distance along the
#: camera's view axis [m] in 24 bits over [0, range] (alpha 0: background); then the page restored.
DEPTH_JS = """
const v = window.flexbaseView, g = arguments[0], range = arguments[1], r = v.renderer;
const size = r.getDrawingBufferSize(new THREE.Vector2()), W = size.x, H = size.y;
const target = new THREE.WebGLRenderTarget(W, H);
v.scene.overrideMaterial = new THREE.ShaderMaterial({
  side: THREE.DoubleSide, uniforms: {range: {value: range}},
  vertexShader: "varying float vDepth; void main() { vec4 p = modelViewMatrix * vec4(position, 1.0); " +
    "vDepth = -p.z; gl_Position = projectionMatrix * p; }",
  fragmentShader: "varying float vDepth; uniform float range; void main() { " +
    "float d = floor(clamp(vDepth / range, 0.0, 1.0) * 16777215.0 + 0.5); float a = floor(d / 65536.0); " +
    "d -= a * 65536.0; float b = floor(d / 256.0); gl_FragColor = vec4(a, b, d - b * 256.0, 255.0) / 255.0; }",
});
const background = v.scene.background, shown = v.scene.children.map(function (o) { return o.visible; });
v.scene.background = null;
v.scene.children.forEach(function (o) { o.visible = o === v.objects[g]; });
const alpha = r.getClearAlpha();
r.setClearAlpha(0);
r.setRenderTarget(target);
r.render(v.scene, v.camera);
r.setRenderTarget(null);
r.setClearAlpha(alpha);
v.scene.overrideMaterial = null;
v.scene.background = background;
v.scene.children.forEach(function (o, i) { o.visible = shown[i]; });
const buf = new Uint8Array(W * H * 4);
r.readRenderTargetPixels(target, 0, 0, W, H, buf);
target.dispose();
let text = "";
for (let i = 0; i < buf.length; i += 8192) text += String.fromCharCode.apply(null, buf.subarray(i, i + 8192));
return [btoa(text), W, H, v.camera.projectionMatrix.elements, v.camera.matrixWorldInverse.elements];
"""
DEPTH_RANGE = 20.0  # m, beyond anything the page's camera frames here


def _depth_image(driver, g: int):
    """Depth [m] (H, W) of the page's object ``g`` drawn alone (inf: background) and its camera: (4, 4) projection
    and view matrices."""
    text, W, H, projection, view = driver.execute_script(DEPTH_JS, g, DEPTH_RANGE)
    rgba = np.frombuffer(base64.b64decode(text), np.uint8).reshape(H, W, 4)[::-1].astype(float)  # GL rows: bottom up
    depth = (rgba[..., 0] * 65536 + rgba[..., 1] * 256 + rgba[..., 2]) / 16777215 * DEPTH_RANGE
    return np.where(rgba[..., 3] > 0, depth, np.inf), np.reshape(projection, (4, 4)).T, np.reshape(view, (4, 4)).T


@pytest.fixture(scope="module")
def ur5_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ur5")
    (folder / "ur5.toml").write_text(UR5_TOML)
    (folder / "s.toml").write_text(UR5_SCENARIO)
    return _run(tmp_path_factory, load_scenario(str(folder / "s.toml")), "ur5-run")


def test_ur5_meshes_are_drawn_where_pinocchio_puts_their_vertices(ur5_run, browser, tmp_path):
    """Each visual of the UR5 drawn alone by the page vs Pinocchio's visual model of the URDF (its mesh vertices, read
    by coal, at the frame's placements) projected with the page's camera.

    A vertex lies on its mesh's surface, so where the page draws the mesh right, some drawn surface within a pixel of
    the vertex's image is at most the depth change across that pixel behind the vertex (the surfaces around a vertex
    meet in it).  A part the page leaves out (wrong triangles: coal 3.0.3's own
    triangles for these files; a wrong scale, placement or index layout) leaves its vertices in front of what is
    drawn or over the background.  Allowed: 2 mm (less than one pixel's footprint at the links' distance from the
    camera, 2.4 to 3.0 mm here) for at most 1 vertex in 2,000 (pixel-thin slivers); coal's triangles hide 0.2 %
    (shoulder) to 2.3 % (base) of the vertices of 4 of the 7 links, the page's none.
    """
    from scipy import ndimage

    page, data = write_view(ur5_run, tmp_path / "ur5.html", exaggerate=1.0)
    view = _open(browser, page)
    assert view["meshFileCount"] == 7 and view["unresolved"] == []
    robot, cols, _ = load_run(ur5_run)
    pm = build_pinocchio(robot)
    share = robot.urdf.parents[4]  # SHARE/example-robot-data/robots/ur_description/urdf/ur5_robot.urdf
    visual = pin.buildGeomFromUrdf(pm.model, str(robot.urdf), pin.GeometryType.VISUAL, package_dirs=[str(share)])
    placements = visual.createData()
    _set(browser, 0)
    x = np.array([cols[f"xi_{j + 1}"][0] for j in range(robot.k)] + [cols[f"q_{j + 1}"][0] for j in range(robot.n)])
    pin.framesForwardKinematics(pm.model, pm.data, x)
    pin.updateGeometryPlacements(pm.model, pm.data, visual, placements)
    assert len(visual.geometryObjects) == 7
    for obj, placement in zip(visual.geometryObjects, placements.oMg):
        depth, projection, camera = _depth_image(browser, view["names"].index(obj.name))
        points = obj.geometry.vertices() @ placement.rotation.T + placement.translation
        seen = np.c_[points, np.ones(len(points))] @ camera.T  # camera frame: looking along -z
        ndc = seen @ projection.T
        ndc = ndc[:, :2] / ndc[:, 3:]
        H, W = depth.shape
        col, row = ((ndc[:, 0] + 1) / 2 * W).astype(int), ((1 - ndc[:, 1]) / 2 * H).astype(int)
        assert (col >= 1).all() and (col < W - 1).all() and (row >= 1).all() and (row < H - 1).all()  # all in view
        nearest = ndimage.minimum_filter(depth, size=3, mode="constant", cval=np.inf)[row, col]
        hidden = -seen[:, 2] < nearest - 2e-3
        assert hidden.mean() <= 1 / 2000, (obj.name, int(hidden.sum()), len(points))


def test_platform_is_drawn_under_the_robot(ur5_run, browser, tmp_path):
    """The generated mount's platform: the box of its 12 kg and [0.3, 0.3, 0.5] kg m^2 (0.5 x 0.5 x 0.224 m), drawn
    with its top face at the URDF's root link (the frame the UR5 stands on), not through the robot's base."""
    from flexbase.robots.model import PLATFORM

    page, data = write_view(ur5_run, tmp_path / "ur5.html", exaggerate=1.0)
    view = _open(browser, page)
    robot, cols, _ = load_run(ur5_run)
    g = view["names"].index(f"{robot.mount.joints[-1]}_body")
    _set(browser, view["frameCount"] - 1)
    world, size = browser.execute_script(
        f"const o = flexbaseView.objects[{g}], p = o.geometry.parameters; o.updateMatrixWorld(true); "
        "return [o.matrixWorld.elements, [p.width, p.height, p.depth]];"
    )
    assert np.allclose(sorted(size), sorted([0.5, 0.5, np.sqrt(6 * (0.3 + 0.3 - 0.5) / 12)]), atol=1e-6)
    corners = np.array(np.meshgrid(*[[-s / 2, s / 2] for s in size])).reshape(3, -1).T
    in_world = corners @ np.reshape(world, (4, 4)).T[:3, :3].T + np.reshape(world, (4, 4)).T[:3, 3]
    pm = build_pinocchio(robot)
    row = _row(cols, browser.execute_script("return flexbaseView.time()"))
    x = np.array([cols[f"xi_{j + 1}"][row] for j in range(robot.k)] + [cols[f"q_{j + 1}"][row] for j in range(robot.n)])
    pin.framesForwardKinematics(pm.model, pm.data, x)
    root = pm.data.oMf[pm.model.getFrameId(PLATFORM)]  # the frame of the URDF's root link
    z = ((in_world - root.translation) @ root.rotation)[:, 2]
    assert abs(z.max()) < 1e-6 and z.min() == pytest.approx(-np.sqrt(0.05), abs=1e-6)


def _dae_triangles(path: Path) -> np.ndarray:
    """(T, 3, 3) vertex positions of the <triangles> of a COLLADA file, node <matrix> transforms applied: a reading
    of the file independent of trimesh/pycollada and of coal/assimp (the subset the UR5's files use)."""
    ns = {"c": "http://www.collada.org/2005/11/COLLADASchema"}
    root = ET.parse(path).getroot()
    by_id = {el.get("id"): el for el in root.iter() if el.get("id")}
    out = []

    def positions(mesh):
        vertices = mesh.find("c:vertices", ns)
        source = by_id[vertices.find("c:input[@semantic='POSITION']", ns).get("source")[1:]]
        return np.array(source.find("c:float_array", ns).text.split(), float).reshape(-1, 3)

    def visit(node, transform):
        matrix = node.find("c:matrix", ns)
        if matrix is not None:
            transform = transform @ np.array(matrix.text.split(), float).reshape(4, 4)
        assert not [c for c in node if c.tag.split("}")[1] in ("translate", "rotate", "scale", "instance_node")]
        for instance in node.findall("c:instance_geometry", ns):
            mesh = by_id[instance.get("url")[1:]].find("c:mesh", ns)
            xyz = positions(mesh) @ transform[:3, :3].T + transform[:3, 3]
            assert not mesh.findall("c:polylist", ns) + mesh.findall("c:polygons", ns)
            for tris in mesh.findall("c:triangles", ns):
                inputs = tris.findall("c:input", ns)
                stride = 1 + max(int(i.get("offset")) for i in inputs)
                offset = int(next(i for i in inputs if i.get("semantic") == "VERTEX").get("offset"))
                index = np.array(tris.find("c:p", ns).text.split(), int).reshape(-1, stride)[:, offset]
                out.append(xyz[index.reshape(-1, 3)])
        for child in node.findall("c:node", ns):
            visit(child, transform)

    for node in root.find("c:library_visual_scenes/c:visual_scene", ns).findall("c:node", ns):
        visit(node, np.eye(4))
    return np.concatenate(out)


def _obj_triangles(path: Path) -> np.ndarray:
    """(T, 3, 3) positions of a Wavefront OBJ's faces (fan-triangulated; ``v`` lines and 1-based ``f`` indices)."""
    v, faces = [], []
    for line in path.read_text().splitlines():
        word, *rest = line.split() or [""]
        if word == "v":
            v.append([float(a) for a in rest[:3]])
        elif word == "f":
            corners = [int(a.split("/")[0]) - 1 for a in rest]
            faces += [(corners[0], corners[i], corners[i + 1]) for i in range(1, len(corners) - 1)]
    return np.array(v)[np.array(faces)]


def _stl_triangles(path: Path) -> np.ndarray:
    """(T, 3, 3) positions of a binary STL's facets."""
    raw = path.read_bytes()
    count = struct.unpack("<I", raw[80:84])[0]
    facet = np.dtype([("normal", "<f4", 3), ("corners", "<f4", (3, 3)), ("attribute", "<u2")])
    return np.frombuffer(raw, facet, count, 84)["corners"].astype(float)


def _same_triangles(a: np.ndarray, b: np.ndarray, tol: float) -> bool:
    """Whether the triangles a and b (T, 3, 3) [m] are the same set, each matched in the other to ``tol`` [m] by a
    description that does not depend on the order of the corners: centroid and sorted edge lengths."""
    from scipy.spatial import cKDTree

    def key(t):
        edges = np.linalg.norm(t - np.roll(t, 1, axis=1), axis=2)
        return np.c_[t.mean(axis=1), np.sort(edges, axis=1)]

    ka, kb = key(a), key(b)
    return len(a) == len(b) and max(cKDTree(kb).query(ka)[0].max(), cKDTree(ka).query(kb)[0].max()) < tol


@pytest.mark.parametrize(
    "robot, reader", [("ur5", _dae_triangles), ("laikago", _obj_triangles), ("xarm7", _stl_triangles)]
)
def test_mesh_triangles_are_the_files(robot, reader):
    """The triangles the page embeds (load_mesh) are the file's, read independently: every UR5 DAE (several parts
    per file node, which coal 3.0.3's loader misindexes), laikago's multi-material OBJ trunk, xarm7's binary STLs."""
    from flexbase.robots.schema import example_robot_data_urdf

    urdf = example_robot_data_urdf(robot)
    files = sorted({resolve_mesh(m.get("filename"), urdf) for m in ET.parse(urdf).getroot().findall(
        "link/visual/geometry/mesh")})
    suffix = {_dae_triangles: ".dae", _obj_triangles: ".obj", _stl_triangles: ".stl"}[reader]
    files = [f for f in files if f.suffix.lower() == suffix]
    assert files
    for path in files:
        vertices, triangles = load_mesh(path)
        assert _same_triangles(vertices[triangles], reader(path), tol=1e-7), path.name  # files hold float32 values


def test_mass_beyond_the_urdf_file_is_drawn():
    """A body the model has and the URDF file has not (as a generated mount's platform) gets its inertia box, under
    the joint's origin."""
    robot = load_robot(str(FLEX7))
    pm = build_pinocchio(robot)
    plain = {o.name for o in robot_geometry(robot, pm, 1.2)[0].geometryObjects}
    assert not any(name.endswith("_body") for name in plain)  # flex7's file holds all its bodies
    platform = pin.SE3(np.eye(3), np.array([0.1, 0.0, 0.05])).act(pin.Inertia.FromBox(12.0, 0.6, 0.4, 0.05))
    pm.model.inertias[robot.k] = pm.model.inertias[robot.k] + platform  # onto the last mount joint
    added = [o for o in robot_geometry(robot, pm, 1.2)[0].geometryObjects if o.name not in plain]
    assert [o.name for o in added] == ["mount_ry_body"]
    assert np.allclose(sorted(2 * added[0].geometry.halfSide), [0.05, 0.4, 0.6], atol=1e-9)
    # at its centre of mass in x and y, its top face (0.05 m high) at the joint's origin: under what stands on it
    assert np.allclose(added[0].placement.translation, [0.1, 0.0, -0.025], atol=1e-12)


def test_inertia_box_has_the_links_inertia():
    for sides in ([0.3, 0.1, 0.05], [0.2, 0.2, 0.2]):
        inertia = pin.Inertia.FromBox(4.0, *sides).inertia  # Pinocchio's box of 4 kg
        rotation = pin.rpy.rpyToMatrix(0.3, -0.2, 1.1)
        got, axes = inertia_box(4.0, rotation @ inertia @ rotation.T, min_side=0.01)
        assert np.allclose(sorted(got), sorted(sides), atol=1e-12)
        assert np.allclose(
            axes @ np.diag(got**2) @ axes.T, rotation @ np.diag(np.square(sides)) @ rotation.T, atol=1e-12
        )


def test_cli_writes_the_page(paper_run, capsys):
    assert cli.main(["view", str(paper_run), "--exaggerate", "3"]) == 0
    assert capsys.readouterr().out.startswith(f"wrote {paper_run / 'view.html'} (")
    page = (paper_run / "view.html").read_text()
    assert '"factor": 3.0' in page and "<script src" not in page and "<link" not in page  # one file, nothing loaded


@pytest.mark.parametrize("case", ["missing", "no-files", "bad-json", "unknown-robot", "bad-out", "bad-factor"])
def test_bad_input_is_one_line_exit_2(case, flex7_run, tmp_path, capsys):
    folder = tmp_path / "run"
    args = []
    if case != "missing":
        folder.mkdir()
    if case not in ("missing", "no-files"):
        shutil.copy(flex7_run / "timeseries.csv", folder)
        summary = json.loads((flex7_run / "summary.json").read_text())
        if case == "unknown-robot":
            summary["robot"] = "no-such-robot"
        (folder / "summary.json").write_text('{"robot": ' if case == "bad-json" else json.dumps(summary))
    if case == "bad-out":
        args = ["--out", str(tmp_path / "view.png")]
    if case == "bad-factor":
        args = ["--exaggerate", "0"]
    assert cli.main(["view", str(folder), *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("flexbase: error: ")
    field = {"unknown-robot": "robot:", "bad-out": "--out:", "bad-factor": "--exaggerate:"}.get(case, "RESULT_DIR:")
    assert field in err
