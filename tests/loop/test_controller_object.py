"""flexbase.Controller: the simulator's control law outside the simulator."""

import importlib.util

import numpy as np
import pytest
from conftest import ROOT

import flexbase
from flexbase.errors import FlexbaseError
from flexbase.loop.simulate import simulate


def _replay(scenario, result):
    """The torques a fresh Controller gives for the states the run logged (measured ab: the previous row's)."""
    ctrl = flexbase.Controller.from_scenario(scenario)
    measured = scenario.base_acceleration == "measured"
    taus = []
    for i in range(len(result.t)):
        ab = (result.ab[i - 1] if i else np.zeros(scenario.robot.k)) if measured else None
        taus.append(ctrl.step(result.t[i], result.xi[i], result.q[i], result.vb[i], result.dq[i], ab=ab))
    return np.array(taus)


@pytest.mark.parametrize("name, changes", [
    ("paper-fast", {}),
    ("paper-fast", {"controller": "pinv-bvs-sd-replan"}),  # a controller with its own gains and a stateful reference
    ("paper-fast", {"base_acceleration": "measured", "torque_limit": 2.0}),
    ("flex7-line", {"duration": 1.0, "settle": 0.1}),
])
def test_replaying_a_runs_states_gives_its_torques(name, changes):
    scenario = flexbase.load_scenario(name).replace(**changes)
    result = simulate(scenario)
    assert result.completed
    np.testing.assert_allclose(_replay(scenario, result), result.tau, rtol=0, atol=1e-9)


def test_reset_restarts_the_reference():
    scenario = flexbase.load_scenario("paper-fast").replace(controller="pinv-bvs-sd-replan")
    ctrl = flexbase.Controller.from_scenario(scenario)
    xi, q, vb, dq = np.zeros(1), scenario.q0, np.array([0.01]), np.zeros(3)
    first = [ctrl.step(i * 1e-3, xi, q, vb, dq) for i in range(200)]
    ctrl.reset()
    again = [ctrl.step(i * 1e-3, xi, q, vb, dq) for i in range(200)]
    np.testing.assert_array_equal(first, again)
    assert not np.allclose(first[0], first[-1])  # the reference moved: the torques are not the same all along


def test_keyword_constructor_equals_the_scenarios():
    scenario = flexbase.load_scenario("paper-fast")
    by_name = flexbase.Controller(scenario.robot, "pinv-vs", q0=scenario.q0, displacement=scenario.displacement,
                                  duration=scenario.duration, gains={"kp": 2e4, "kv": 200.0, "g_b": 30.0})
    from_file = flexbase.Controller.from_scenario(scenario)
    state = (0.5, np.array([1e-3]), scenario.q0 + 0.01, np.array([0.02]), np.array([0.1, -0.1, 0.2]))
    np.testing.assert_array_equal(by_name.step(*state), from_file.step(*state))


def test_own_gains_are_set_by_name_and_checked():
    """A law's own gain (rho of pinv-bvs-sd-replan, the controller test_reset_restarts_the_reference compiles)."""
    scenario = flexbase.load_scenario("paper-fast")
    kw = dict(q0=scenario.q0, displacement=scenario.displacement, duration=scenario.duration)
    state = (0.5, np.array([1e-3]), scenario.q0, np.array([0.05]), np.array([0.1, -0.1, 0.2]))
    law = "pinv-bvs-sd-replan"
    default = flexbase.Controller(scenario.robot, law, **kw).step(*state)
    assert np.array_equal(default, flexbase.Controller(scenario.robot, law, gains={"rho": 0.2}, **kw).step(*state))
    assert not np.allclose(default, flexbase.Controller(scenario.robot, law, gains={"rho": 2.0}, **kw).step(*state))
    with pytest.raises(
        FlexbaseError,
        match=r"gains\.rho: unknown key; allowed: kp, kv, g_b, b_b_threshold, vs_cutoff "
        r"\(the gains of controller 'pinv'\)",
    ):
        flexbase.Controller(scenario.robot, "pinv", gains={"rho": 0.5}, **kw)
    ctrl = flexbase.Controller(scenario.robot, "pinv-vs", base_acceleration="measured", **kw)
    with pytest.raises(FlexbaseError, match="^ab: "):
        ctrl.step(*state)


def test_the_example_closes_the_controller_on_a_hand_written_mujoco_model():
    """examples/mujoco_own_model.py (MJCF written by hand) reproduces paper-slow's peak base deflection within 1 %."""
    spec = importlib.util.spec_from_file_location("example", ROOT / "examples" / "mujoco_own_model.py")
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    out = example.run("paper-slow")
    reference = simulate(flexbase.load_scenario("paper-slow")).summary()["peak_base_deflection_m"]
    assert out["peak_base_deflection_m"] == pytest.approx(reference, rel=0.01)
    assert "flexbase" not in example.MJCF.lower().split("by hand")[1]  # the model is the hand-written one


def _quintic_line(p0, d, T, t):
    """The paper's line written out here: p0 + sigma(t/T) d and its two time derivatives."""
    s = min(max(t / T, 0.0), 1.0)
    sig, ds, dds = 10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4, 60 * s - 180 * s**2 + 120 * s**3
    return p0 + sig * d, ds / T * d, dds / T**2 * d


SHORT = {"displacement": [-0.1, 0.0], "duration": 0.3, "settle": 0.2}


@pytest.mark.parametrize("controller", ["pinv-vs", "pinv-bvs-sd-zvd"])
def test_a_target_from_outside_gives_the_runs_torques(controller):
    """A run's logged states replayed with its own reference passed as ``target`` at every step, to a Controller
    built with the path and to one built without: the run's torques (to 1e-9 N m).  pinv-vs: the line written out
    here.  pinv-bvs-sd-zvd (the recommended controller): the run's shaped reference, sampled, which the
    controller then tracks with its feedback law, as it tracks a target it is given (it cannot shape one)."""
    from flexbase.controllers.trajectory import path_reference
    from flexbase.loop.setup import setup_run

    scenario = flexbase.load_scenario("paper-fast").replace(controller=controller, **SHORT)
    run = simulate(scenario)
    assert run.completed
    p0, d = run.info.path_start, np.array(SHORT["displacement"])
    if controller == "pinv-vs":
        targets = [_quintic_line(p0, d, 0.3, t) for t in run.t]
    else:
        ref_p = setup_run(scenario, compiled=False).ref_p
        targets = [path_reference(t, np.zeros(2), None, 1, ref_p)[:3] for t in run.t]
    with_path = flexbase.Controller.from_scenario(scenario)
    without = flexbase.Controller(scenario.robot, controller, q0=scenario.q0, gains={"kp": 2e4, "kv": 200.0,
                                                                                   "g_b": 30.0})
    for ctrl in (with_path, without):
        taus = [ctrl.step(t, run.xi[i], run.q[i], run.vb[i], run.dq[i], target=targets[i])
                for i, t in enumerate(run.t)]
        np.testing.assert_allclose(taus, run.tau, rtol=0, atol=1e-9)
    assert np.abs(run.tau).max() > 1.0


def test_a_controller_without_a_path_needs_a_target_at_every_step():
    robot = flexbase.load_scenario("paper-fast").robot
    ctrl = flexbase.Controller(robot, "pinv-bvs-sd-zvd", q0=[0.0, 0.5, 0.5])
    state = (0.0, np.zeros(1), np.array([0.0, 0.5, 0.5]), np.zeros(1), np.zeros(3))
    with pytest.raises(FlexbaseError, match=r"^target: this controller was built without a path; pass target = "
                                            r"\(p, v, a\), 2 values each, at every step$"):
        ctrl.step(*state)
    p = np.array([0.77, 0.31])
    for target, message in (((p, p), r"^target: must be \(p, v, a\), three arrays of 2 values each"),
                            ((p, [0.0, 0.0, 0.0], p), r"^target\.v: must have 2 values, got 3$"),
                            ((p, [0.0, np.nan], p), r"^target\.v: must be finite")):
        with pytest.raises(FlexbaseError, match=message):
            ctrl.step(*state, target=target)
    assert ctrl.step(*state, target=(p, np.zeros(2), np.zeros(2))).shape == (3,)
    with pytest.raises(FlexbaseError, match=r"^duration: a path needs both displacement and duration"):
        flexbase.Controller(robot, "pinv-vs", q0=[0.0, 0.5, 0.5], displacement=[-0.1, 0.0])


def test_the_teleoperation_example_equals_its_reference_fed_as_a_trajectory_file(tmp_path):
    """examples/teleop_own_model.py: the operator's target tracked one sample at a time on the hand-written MuJoCo
    model, and the same samples written as a ``trajectory`` file (t, p, v, a) tracked by
    ``Controller.from_scenario`` on the same model: the same run.  The file's quintic Hermite passes p, v, a at
    every sample exactly but for the rounding of its coefficients (~1e-16 relative), which the tip gains
    (kp = 2e4 s^-2) and 3 s of closed loop leave far below the 1e-8 N m asserted, on torques of ~0.1 N m."""
    spec = importlib.util.spec_from_file_location("teleop", ROOT / "examples" / "teleop_own_model.py")
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    t, p, v, a = example.operator(example.start_tip(), 3.0, seed=1)
    robot = flexbase.load_scenario("paper-slow").robot
    live = example.closed_loop(flexbase.Controller(robot, "pinv-bvs-sd", q0=example.Q0), len(t), (p, v, a))
    columns = np.column_stack([t, p, v, a])
    (tmp_path / "operator.csv").write_text("t,p_x,p_y,v_x,v_y,a_x,a_y\n" + "".join(
        ",".join(repr(float(x)) for x in row) + "\n" for row in columns))
    (tmp_path / "s.toml").write_text('robot = "paper-3r"\ncontroller = "pinv-bvs-sd"\nsettle = 0.0\n[initial]\n'
                                     'q = [0.0, 0.5, 0.5]\n[path]\ntype = "trajectory"\nfile = "operator.csv"\n')
    scenario = flexbase.load_scenario(tmp_path / "s.toml")
    from_file = example.closed_loop(flexbase.Controller.from_scenario(scenario), len(t))
    assert np.ptp(p, axis=0).min() > 0.01 and np.abs(live["tau"]).max() > 0.05  # the operator moves the arm
    assert np.linalg.norm(live["tip"] - p, axis=1).max() < 1e-5  # and the tip follows
    np.testing.assert_allclose(from_file["tau"], live["tau"], rtol=0, atol=1e-8)
