"""The compiled planar fast path equals Pinocchio to 1e-10, term by term and in closed loop."""

import numpy as np
from conftest import random_states

from flexbase.dynamics.pinocchio import build_pinocchio, pinocchio_forward, pinocchio_terms
from flexbase.dynamics.planar import planar_forward, planar_params, planar_terms
from flexbase.loop.scenario import load_scenario
from flexbase.loop.simulate import simulate

NAMES = ("M", "nle", "Jt", "Jtdv", "tip", "com", "Jc", "Jcdv")


def test_terms_equal_pinocchio(planar_robot):
    pm = build_pinocchio(planar_robot)
    p = planar_params(planar_robot)
    m = planar_robot.m
    for x in random_states(planar_robot, 30, seed=11):
        ref = pinocchio_terms(x, pm)
        fast = planar_terms(x, p)
        for name, a, b in zip(NAMES, ref, fast):
            np.testing.assert_allclose(b, a, rtol=0, atol=1e-10, err_msg=name)
        assert fast[2].shape == (m, planar_robot.nv)


def test_forward_equal_pinocchio(planar_robot):
    pm = build_pinocchio(planar_robot)
    p = planar_params(planar_robot)
    rng = np.random.default_rng(12)
    for x in random_states(planar_robot, 30, seed=13):
        tau = rng.normal(scale=5.0, size=planar_robot.n)
        acc = planar_forward(x, tau, p, np.empty(x.shape[0] // 2))
        np.testing.assert_allclose(acc, pinocchio_forward(x, tau, pm), rtol=0, atol=1e-10)


def test_compiled_loop_equals_python_loop_on_pinocchio():
    """The same closed loop run as machine code on the planar path and as Python on Pinocchio."""
    scenario = load_scenario("paper-fast").replace(settle=0.5)
    fast = simulate(scenario)
    ref = simulate(scenario, compiled=False)
    assert fast.completed and ref.completed
    for name in ("xi", "q", "dq", "tau", "det_jvs"):
        np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=0, atol=1e-8, err_msg=name)
