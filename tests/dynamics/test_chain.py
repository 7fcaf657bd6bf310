"""The compiled chain dynamics equal Pinocchio to 1e-10, term by term, on every shipped URDF robot and more.

Robots: every robot TOML shipped in data/robots, flex7 with the pose task,
tests/data/tilt7 (a mount whose third base joint is revolute about an
unaligned axis; prismatic and unaligned arm joints, rotated frames, merged
links, coupled K_b and D_b), the planar presets, and a hand-built branched
tree; each with gravity off and on.  Beyond Pinocchio: the work-energy
balance along an RK4 trajectory of ``chain_forward``.
"""

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from conftest import DATA, ROOT, random_states, write_flex7_pose

from flexbase.dynamics.chain import chain_forward, chain_params, chain_terms
from flexbase.dynamics.pinocchio import (
    PinocchioModel,
    build_pinocchio,
    pinocchio_forward,
    pinocchio_terms,
    set_orientation_origin,
)
from flexbase.errors import FlexbaseError
from flexbase.loop.scenario import load_scenario
from flexbase.loop.simulate import simulate
from flexbase.robots.model import paper_3r, planar_4r_xy
from flexbase.robots.schema import load_robot_toml
from flexbase.structs import Terms

SHIPPED = sorted((ROOT / "src/flexbase/data/robots").glob("*.toml"))
TILT7 = DATA / "tilt7.toml"
GRAVITY = {"off": np.zeros(3), "on": np.array([0.3, -0.2, -9.81])}


def _robot(name, folder):
    if name == "flex7-pose":
        return load_robot_toml(write_flex7_pose(folder))
    if name == "paper-3r":
        return paper_3r()
    if name == "planar-4r-xy":
        return planar_4r_xy()
    return load_robot_toml(TILT7 if name == "tilt7" else name)


@pytest.fixture(params=[*(str(p) for p in SHIPPED), "flex7-pose", "tilt7", "paper-3r", "planar-4r-xy"])
def robot_name(request):
    return request.param


@pytest.fixture(params=list(GRAVITY))
def models(request, robot_name, tmp_path):
    """(robot, PinocchioModel, ChainParams), the pose task's orientation origin set (on both) at a random state."""
    robot = dataclasses.replace(_robot(robot_name, tmp_path), gravity=GRAVITY[request.param])
    pm = build_pinocchio(robot)
    p = chain_params(pm)
    if robot.m == 6:
        x0 = random_states(robot, 1, seed=20)[0]
        set_orientation_origin(pm, x0)
        assert not np.allclose(p.R0, np.eye(3))
    return robot, pm, p


def test_shipped_robots_are_covered():
    assert any(p.name == "flex7.toml" for p in SHIPPED)


def test_terms_equal_pinocchio(models):
    robot, pm, p = models
    for x in random_states(robot, 20, seed=21):
        ref = pinocchio_terms(x, pm)
        fast = chain_terms(x, p)
        assert isinstance(fast, Terms)
        for name, a, b in zip(Terms._fields, ref, fast):
            assert b.shape == np.shape(a), name
            np.testing.assert_allclose(b, a, rtol=0, atol=1e-10, err_msg=name)


def test_forward_equal_pinocchio(models):
    robot, pm, p = models
    rng = np.random.default_rng(22)
    for x in random_states(robot, 20, seed=23):
        tau = rng.normal(scale=5.0, size=robot.n)
        ref = pinocchio_forward(x, tau, pm)
        # 1e-10 in absolute terms up to unit size, relative beyond: a light wrist reaches 3e4 rad/s^2 at these
        # random states, where 1e-10 absolute would be 1.5 ulp (both engines round differently)
        acc = chain_forward(x, tau, p, np.empty(x.shape[0] // 2))
        np.testing.assert_allclose(acc, ref, rtol=0, atol=1e-10 * max(1.0, np.abs(ref).max()))


def test_terms_are_not_overwritten_by_forward():
    robot = load_robot_toml(TILT7)
    p = chain_params(build_pinocchio(robot))
    x, y = random_states(robot, 2, seed=24)
    terms = chain_terms(x, p)
    kept = [a.copy() for a in terms]
    chain_forward(y, np.ones(robot.n), p, np.empty(robot.k + robot.n))
    chain_terms(y, p)
    for name, a, b in zip(Terms._fields, kept, terms):
        np.testing.assert_array_equal(b, a, err_msg=name)


def _tree():
    """A branched tree: a prismatic root carrying two arms; the 'arm' is the second, the tip on the first."""
    model = pin.Model()
    rng = np.random.default_rng(25)

    def body():
        A = rng.normal(size=(3, 3))
        return pin.Inertia(rng.uniform(0.5, 2.0), rng.normal(scale=0.1, size=3), A @ A.T / 10 + 0.01 * np.eye(3))

    def place():
        return pin.SE3(pin.exp3(rng.normal(scale=0.5, size=3)), rng.normal(scale=0.2, size=3))

    root = model.addJoint(0, pin.JointModelPrismaticUnaligned(np.array([0.6, 0.0, 0.8])), place(), "root")
    model.appendBodyToJoint(root, body(), pin.SE3.Identity())
    a1 = model.addJoint(root, pin.JointModelRY(), place(), "a1")
    model.appendBodyToJoint(a1, body(), pin.SE3.Identity())
    a2 = model.addJoint(a1, pin.JointModelRevoluteUnaligned(np.array([0.0, 0.6, 0.8])), place(), "a2")
    model.appendBodyToJoint(a2, body(), pin.SE3.Identity())
    b1 = model.addJoint(root, pin.JointModelRX(), place(), "b1")
    model.appendBodyToJoint(b1, body(), pin.SE3.Identity())
    b2 = model.addJoint(b1, pin.JointModelPZ(), place(), "b2")
    model.appendBodyToJoint(b2, body(), pin.SE3.Identity())
    b3 = model.addJoint(b2, pin.JointModelRZ(), place(), "b3")
    model.appendBodyToJoint(b3, body(), pin.SE3.Identity())
    tip = model.addFrame(pin.Frame("tip", a2, place(), pin.FrameType.OP_FRAME))
    model.gravity.linear = GRAVITY["on"]
    return PinocchioModel(model=model, data=model.createData(), tip_id=tip, arm_root=b1, k=1, n=5, m=3,
                          K_b=np.array([[800.0]]), D_b=np.array([[1.5]]), D_m=np.full(5, 0.1))


def test_branched_tree_equals_pinocchio():
    pm = _tree()
    p = chain_params(pm)
    rng = np.random.default_rng(26)
    for _ in range(20):
        x = np.concatenate([rng.uniform(-0.2, 0.2, 6), rng.uniform(-2, 2, 6)])
        for name, a, b in zip(Terms._fields, pinocchio_terms(x, pm), chain_terms(x, p)):
            np.testing.assert_allclose(b, a, rtol=0, atol=1e-10, err_msg=name)
        tau = rng.normal(size=5)
        acc = chain_forward(x, tau, p, np.empty(x.shape[0] // 2))
        np.testing.assert_allclose(acc, pinocchio_forward(x, tau, pm), rtol=0, atol=1e-10)


def test_unsupported_joints_and_armature_are_refused():
    pm = build_pinocchio(load_robot_toml(TILT7))
    armature = pm.model.armature.copy()
    armature[2] = 0.1
    pm.model.armature = armature
    with pytest.raises(FlexbaseError, match="armature"):
        chain_params(pm)
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    model.appendBodyToJoint(j, pin.Inertia.Random(), pin.SE3.Identity())
    pm = PinocchioModel(model=model, data=model.createData(), tip_id=0, arm_root=1, k=0, n=3, m=3,
                        K_b=np.zeros((0, 0)), D_b=np.zeros((0, 0)), D_m=np.zeros(3))
    with pytest.raises(
        FlexbaseError, match=r"^urdf: joint 'ball' is a Pinocchio JointModelSpherical; .*allowed: JointModelRX"
    ):
        chain_params(pm)


def test_energy_balance_along_an_rk4_trajectory():
    """d/dt (kinetic + gravity + spring energy) = tau . dq - vb D_b vb - dq D_m dq, integrated over 0.3 s.

    The energies come from Pinocchio's kinematics only (computeKineticEnergy,
    computePotentialEnergy); no dynamics algorithm enters the reference.  RK4
    at 0.1 ms and Simpson's rule on the power close the balance to about 1e-8 J
    of the ~40 J that flow in and out (a wrong Coriolis, gravity or spring term
    would leave joules).
    """
    robot = load_robot_toml(TILT7)
    pm = build_pinocchio(robot)
    p = chain_params(pm)
    model, data, k, nv = pm.model, pm.data, robot.k, robot.nv
    x = random_states(robot, 1, seed=27)[0]
    h, steps = 1e-4, 3000

    def tau(t):
        return 3.0 * np.sin(7.0 * t + np.arange(robot.n))

    def energy(x):
        q, v = x[:nv], x[nv:]
        spring = 0.5 * q[:k] @ robot.K_b @ q[:k]
        return pin.computeKineticEnergy(model, data, q, v) + pin.computePotentialEnergy(model, data, q) + spring

    def power(t, x):
        vb, dq = x[nv:nv + k], x[nv + k:]
        return tau(t) @ dq - vb @ robot.D_b @ vb - dq @ (robot.D_m * dq)

    def f(t, x):
        return np.concatenate([x[nv:], chain_forward(x, tau(t), p, np.empty(nv))])

    E0, P = energy(x), [power(0.0, x)]
    for i in range(steps):  # classical RK4 with the torque as a function of time
        t = i * h
        k1 = f(t, x)
        k2 = f(t + h / 2, x + h / 2 * k1)
        k3 = f(t + h / 2, x + h / 2 * k2)
        k4 = f(t + h, x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        P.append(power(t + h, x))
    P = np.array(P)
    work = h / 3 * (P[0] + P[-1] + 4 * P[1:-1:2].sum() + 2 * P[2:-1:2].sum())
    exchanged = np.abs(P).sum() * h
    assert exchanged > 1.0  # the check means something: joules flow in and out
    assert abs(energy(x) - E0 - work) < 1e-8 * exchanged


@pytest.mark.parametrize("name, changes", [
    ("flex7-line", {"settle": 0.2}),
    ("panda-mount-line", {"settle": 0.2}),  # gravity on, started at the equilibrium, fingers locked
    ("xarm7-mount-line", {"settle": 0.2, "controller": "pinv-vs"}),
])
def test_compiled_loop_equals_python_loop_on_pinocchio(name, changes):
    """The closed loop run as machine code on the compiled chain and as Python around Pinocchio agree to 1e-8."""
    scenario = load_scenario(name).replace(**changes)
    fast = simulate(scenario)
    ref = simulate(scenario, compiled=False)
    assert fast.completed and ref.completed
    for signal in ("xi", "q", "dq", "tau", "det_jvs"):
        np.testing.assert_allclose(getattr(fast, signal), getattr(ref, signal), rtol=0, atol=1e-8, err_msg=signal)
