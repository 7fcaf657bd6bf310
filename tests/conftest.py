import os
from pathlib import Path

import numpy as np
import pytest

from flexbase.dynamics.pinocchio import build_pinocchio, pinocchio_terms
from flexbase.files import shipped_files
from flexbase.robots.model import paper_3r, planar_4r_xy

ROOT = Path(__file__).resolve().parents[1]  # the repository
DATA = ROOT / "tests" / "data"  # the tests' own robots
FLEX7_URDF = shipped_files("robots")["flex7"].with_suffix(".urdf")


@pytest.fixture(params=["paper-3r", "planar-4r-xy"])
def planar_robot(request):
    return {"paper-3r": paper_3r, "planar-4r-xy": planar_4r_xy}[request.param]()


def short_scenario(controller: str) -> str:
    """A scenario TOML of ``controller`` on paper-3r: 0.1 m in -x in 0.3 s, then 0.2 s, the paper's G_b."""
    return f"""# a short paper-3r line
robot = "paper-3r"
controller = "{controller}"
settle = 0.2
[initial]
q = [0.0, 0.5, 0.5]
[path]
type = "line"
displacement = [-0.1, 0.0]
duration = 0.3
[gains]
g_b = 30.0
"""


def random_states(robot, count, seed):
    """Random states x = [xi, q, vb, dq]: deflections of centimetres, any angles, moderate speeds."""
    rng = np.random.default_rng(seed)
    k, n = robot.k, robot.n
    return [np.concatenate([rng.uniform(-0.05, 0.05, k), rng.uniform(-np.pi, np.pi, n),
                            rng.uniform(-0.5, 0.5, k), rng.uniform(-2, 2, n)]) for _ in range(count)]


def blocks(robot, x):
    """The arguments of a controller's resolve at state ``x``, from Pinocchio: (J, H_bm, H_m, vb, dq)."""
    M, nle, Jt, *_ = pinocchio_terms(x, build_pinocchio(robot))
    k = robot.k
    return (np.ascontiguousarray(Jt[:, k:]), np.ascontiguousarray(M[:k, k:]), np.ascontiguousarray(M[k:, k:]),
            x[robot.nv:robot.nv + k], x[robot.nv + k:])



def control_input(J, H_bm, H_m, vb, dq, xi=None, q=None, w=None, tau_0=None, tau_max=None, q_min=None, q_max=None,
                  dq_max=None):
    """A :class:`flexbase.structs.ControlInput` (base undeflected and arm at zero unless ``xi``, ``q`` are given;
    no task acceleration, torque bias, torque, position or speed limit unless ``w``, ``tau_0``, ``tau_max``,
    ``q_min``, ``q_max``, ``dq_max`` are given)."""
    from flexbase.structs import ControlInput

    m, (k, n) = J.shape[0], H_bm.shape
    inf = np.full(n, np.inf)
    return ControlInput(np.ascontiguousarray(J), np.ascontiguousarray(H_bm), np.ascontiguousarray(H_m),
                        np.zeros(k) if xi is None else xi, np.zeros(n) if q is None else q, vb, dq,
                        np.zeros(m) if w is None else w, np.zeros(n) if tau_0 is None else tau_0,
                        inf if tau_max is None else tau_max, -inf if q_min is None else q_min,
                        inf if q_max is None else q_max, inf if dq_max is None else dq_max)


def resolve(name, J, H_bm, H_m, vb, dq, params):
    """Controller ``name``'s resolve on these matrices; ``params = (G_b, threshold)`` (the paper's switching
    rule alone) or ``(G_b, threshold, vs_cutoff)``, its own gains at their defaults."""
    from flexbase.controllers import control_params, get_controller

    law = get_controller(name)
    G_b, threshold, cutoff = (*params, 0.0)[:3]
    return law.resolve(control_input(J, H_bm, H_m, vb, dq), control_params(law, G_b, threshold, cutoff))


def write_flex7_pose(folder, tip_frame="tool"):
    """The shipped flex7 arm (n = 7, its 4-direction mount: k = 4) given the 6-D pose task; returns the robot TOML."""
    text = (f'urdf = "{FLEX7_URDF.as_posix()}"\ntip_frame = "{tip_frame}"\ntask = "pose"\n'
            + "".join(f'[[base]]\njoint = "mount_{j}"\nstiffness = {s}\ndamping = 2.0\n'
                      for j, s in (("x", 3000.0), ("y", 3000.0), ("rx", 4000.0), ("ry", 4000.0))))
    path = folder / "flex7_pose.toml"
    path.write_text(text)
    return path


if os.environ.get("FLEXBASE_COMPILE_REPORT"):  # numba's compile seconds per test and fixture, appended to this file
    from flexbase._cache import CompileClock

    def _record(name: str, clock) -> None:
        if clock.seconds:
            with open(os.environ["FLEXBASE_COMPILE_REPORT"], "a") as f:
                f.write(f"{clock.seconds:.2f}\t{name}\n")

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_call(item):
        with CompileClock() as clock:
            yield
        _record(item.nodeid, clock)

    @pytest.hookimpl(hookwrapper=True)
    def pytest_fixture_setup(fixturedef, request):
        with CompileClock() as clock:
            yield
        _record(f"{request.node.nodeid} [fixture {fixturedef.argname}]", clock)
