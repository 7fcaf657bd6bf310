"""The optimal-control problem (flexbase.optimal): its derivatives, its dynamics against the plant's, its solution.

References: central finite differences for every derivative the solver reads (step 1e-6: truncation and
rounding both near 1e-10 relative, so 1e-6 leaves four orders of margin); the plant's own RK4
(:func:`flexbase.plants.make_plant`, compiled dynamics) for the problem's dynamics.
"""

import numpy as np
import pytest
from conftest import random_states, write_flex7_pose

import flexbase
from flexbase.dynamics.pinocchio import base_equilibrium, build_pinocchio, set_orientation_origin
from flexbase.loop.metrics import OCP_FIELDS
from flexbase.loop.setup import run_context
from flexbase.optimal.energy import VibrationEnergy
from flexbase.optimal.problem import Dynamics, TipError, Weights, build_problem, rk4_step, substeps_for
from flexbase.optimal.solve import Setup, initial_guess, run_cost, solve
from flexbase.plants import make_plant
from flexbase.robots.schema import load_robot_toml

EPS = 1e-6


def central(f, x, eps=EPS):
    """Central differences of ``f`` at ``x``: (f's size, x's size)."""
    cols = [(np.atleast_1d(f(x + eps * e)) - np.atleast_1d(f(x - eps * e))) / (2 * eps) for e in np.eye(len(x))]
    return np.array(cols).T


def relative(a, b):
    return np.abs(a - b).max() / max(np.abs(b).max(), 1e-12)


@pytest.fixture(params=["paper-3r", "xarm7-mount", "flex7-pose"])
def model_and_state(request, tmp_path):
    """A Pinocchio model (planar; rotational mount axes under gravity; the 6-D pose task) and a random state."""
    if request.param == "flex7-pose":
        robot = load_robot_toml(write_flex7_pose(tmp_path))
    else:
        robot = flexbase.load_robot(request.param)
    pm = build_pinocchio(robot)
    x = random_states(robot, 1, seed=3)[0]
    x[: robot.k] *= 0.2  # deflections of millimetres: near the mount's rest
    if robot.m == 6:
        set_orientation_origin(pm, random_states(robot, 1, seed=4)[0])
    return robot, pm, x


def test_dynamics_derivatives_match_finite_differences(model_and_state):
    robot, pm, x = model_and_state
    tau = np.random.default_rng(1).normal(0.0, 2.0, robot.n)
    dyn = Dynamics(pm)
    a, a_x, a_u = dyn.derivatives(x, tau)
    assert np.allclose(a, dyn.acceleration(x, tau), rtol=0, atol=1e-10 * max(1.0, np.abs(a).max()))
    assert relative(a_x, central(lambda y: dyn.acceleration(y, tau), x)) < 1e-6
    assert relative(a_u, central(lambda u: dyn.acceleration(x, u), tau)) < 1e-6


@pytest.mark.parametrize("substeps", [1, 3])
def test_rk4_step_derivatives_match_finite_differences(model_and_state, substeps):
    robot, pm, x = model_and_state
    tau = np.random.default_rng(2).normal(0.0, 2.0, robot.n)
    dyn = Dynamics(pm)
    h = 0.003 * substeps
    x_next, Fx, Fu = rk4_step(dyn, x, tau, h, derivatives=True, substeps=substeps)
    step = lambda y, u: rk4_step(dyn, y, u, h, substeps=substeps)  # noqa: E731
    assert np.allclose(x_next, step(x, tau), rtol=1e-12, atol=1e-12)  # ABA and its derivatives' ddq
    assert relative(Fx, central(lambda y: step(y, tau), x)) < 1e-6
    assert relative(Fu, central(lambda u: step(x, u), tau)) < 1e-6


def test_substeps_keep_the_fastest_mode_stable():
    """xarm7's light wrist with its joint damping is stiff (|lambda| ~ 360 1/s at the start): one RK4 step of
    10 ms is unstable there (h lambda < -2.79), the substeps of :func:`substeps_for` are not.

    Reference: the exact map of the linearisation over 10 ms, exp(A h), whose spectral radius is
    exp(h max Re lambda) (above 1: the unpowered arm falls under gravity)."""
    from scipy.linalg import expm

    scenario = flexbase.load_scenario("xarm7-mount-line")
    robot = scenario.robot
    dyn = Dynamics(build_pinocchio(robot))
    x0 = np.concatenate([scenario.xi0, scenario.q0, scenario.vb0, np.zeros(robot.n)])
    tau = np.zeros(robot.n)
    nv = robot.nv
    A = np.block([[np.zeros((nv, nv)), np.eye(nv)], [dyn.derivatives(x0, tau)[1]]])
    spectral_radius = lambda F: np.abs(np.linalg.eigvals(F)).max()  # noqa: E731
    exact = spectral_radius(expm(0.01 * A))
    assert spectral_radius(rk4_step(dyn, x0, tau, 0.01, derivatives=True)[1]) > 1.5 * exact
    substeps = substeps_for(dyn, x0, tau, 0.01)
    assert substeps > 1
    stepped = spectral_radius(rk4_step(dyn, x0, tau, 0.01, derivatives=True, substeps=substeps)[1])
    assert stepped == pytest.approx(exact, rel=0.02)


def test_tip_error_jacobian_matches_finite_differences(model_and_state):
    robot, pm, x = model_and_state
    tip = TipError(pm)
    p_d = -tip.error(x, np.zeros(robot.m)) + 0.01  # 1 cm (and 0.01 rad) from the tip
    e, de = tip.error(x, p_d, jacobian=True)
    assert np.allclose(e, tip.error(x, p_d))
    assert np.abs(e).max() == pytest.approx(0.01, rel=0.05)
    assert relative(de, central(lambda y: tip.error(y, p_d), x)) < 1e-6


def test_vibration_energy_gradient_matches_finite_differences(model_and_state):
    robot, pm, x = model_and_state
    energy = VibrationEnergy(pm, base_equilibrium(pm, x[robot.k : robot.nv]), x[robot.k : robot.nv])
    value, grad, hess = energy.derivatives(x)
    assert value == pytest.approx(energy.value(x), rel=1e-12)
    assert relative(grad, central(energy.value, x)[0]) < 1e-6
    assert np.allclose(hess[robot.nv : robot.nv + robot.k, robot.nv : robot.nv + robot.k], energy.inertia(x))


@pytest.mark.parametrize("name", ["xarm7-mount-line", "panda-mount-line"])
def test_vibration_energy_is_zero_at_rest_in_the_equilibrium_of_any_configuration(name):
    """Under gravity a tilting mount's equilibrium moves with the arm: at rest in the equilibrium of another
    configuration (Newton's, base_equilibrium) the energy and its gradient vanish, where SPEC's
    1/2 dxi^T K_b dxi about the start's equilibrium does not."""
    scenario = flexbase.load_scenario(name)
    robot = scenario.robot
    pm = build_pinocchio(robot)
    energy = VibrationEnergy(pm, scenario.xi_eq, scenario.q0)
    q = scenario.q0 + np.random.default_rng(8).uniform(-0.3, 0.3, robot.n)
    xi = base_equilibrium(pm, q, scenario.xi_eq)
    rest = np.concatenate([xi, q, np.zeros(robot.nv)])
    spring = 0.5 * (xi - scenario.xi_eq) @ robot.K_b @ (xi - scenario.xi_eq)
    value, grad, _ = energy.derivatives(rest)
    assert spring > 1e-4  # the equilibrium moved: mJ of SPEC's energy in a base at rest
    assert value < 1e-12 * spring
    assert np.abs(grad).max() < 1e-6 * np.abs(robot.K_b @ (xi - scenario.xi_eq)).max()  # SPEC's energy's gradient


@pytest.mark.parametrize("name", ["xarm7-mount-line", "panda-mount-line"])
def test_vibration_energy_is_the_potential_energy_stored_about_the_equilibrium(name):
    """At the start's configuration, a base deflected by delta from its equilibrium holds the spring's and gravity's
    potential energy V(xi_eq + delta) - V(xi_eq) (Pinocchio's computePotentialEnergy plus 1/2 xi^T K_b xi): the
    energy equals it to second order, the relative error O(|delta|)."""
    import pinocchio as pin

    scenario = flexbase.load_scenario(name)
    robot = scenario.robot
    pm = build_pinocchio(robot)
    energy = VibrationEnergy(pm, scenario.xi_eq, scenario.q0)

    def potential(xi):
        return pin.computePotentialEnergy(pm.model, pm.data, np.concatenate([xi, scenario.q0])) + 0.5 * xi @ pm.K_b @ xi

    rng = np.random.default_rng(9)
    for size in (1e-3, 1e-4):
        delta = size * rng.normal(size=robot.k)
        stored = potential(scenario.xi_eq + delta) - potential(scenario.xi_eq)
        value = energy.value(np.concatenate([scenario.xi_eq + delta, scenario.q0, np.zeros(robot.nv)]))
        assert value == pytest.approx(stored, rel=50 * size)


def test_energy_is_the_spring_and_the_base_kinetic_energy():
    """paper-3r's base translates with the whole robot: H_b is the total mass, 5 + 1 + 1 + 0.5 kg."""
    robot = flexbase.load_robot("paper-3r")
    energy = VibrationEnergy(build_pinocchio(robot), np.zeros(1), np.zeros(3))
    x = np.array([0.01, 0.3, 0.2, 0.1, 0.4, 1.0, -2.0, 0.5])
    assert energy.value(x) == pytest.approx(0.5 * 500.0 * 0.01**2 + 0.5 * 7.5 * 0.4**2, rel=1e-12)


@pytest.mark.parametrize("name", ["paper-fast", "xarm7-mount-line"])
def test_problem_dynamics_are_the_plants(name):
    """One node's step is the pinocchio plant's RK4 step (compiled dynamics) with the torque held."""
    scenario = flexbase.load_scenario(name)
    robot = scenario.robot
    dyn = Dynamics(build_pinocchio(robot))
    plant = make_plant("pinocchio", robot, scenario.dt, 1)
    rng = np.random.default_rng(5)
    for x in random_states(robot, 3, seed=6):
        x[: robot.k] *= 0.1
        tau = rng.normal(0.0, 1.0, robot.n)
        expected, _ = plant.step(x, tau, scenario.dt, plant.params)
        assert np.abs(rk4_step(dyn, x, tau, scenario.dt) - expected).max() < 1e-10


def _small_problem(scenario, seconds, dt):
    """The problem of a scenario's first ``seconds`` on a grid of ``dt`` [s], the reference the loop tracks."""
    setup = Setup.from_run(run_context(scenario))
    stride = setup.stride(dt)
    p_des = setup.reference[: int(round(seconds / scenario.dt)) + 1 : stride]
    problem = build_problem(setup.pm, setup.x0, p_des, dt, Weights(1e6, 1e-4, dt), setup.xi_eq, setup.tau_max)
    return problem, setup.pm, setup.x0, p_des


@pytest.mark.parametrize("name", ["paper-fast", "xarm7-mount-line"])
def test_solution_replayed_open_loop_in_the_plant(name):
    """The solution's torques, replayed open loop in the pinocchio plant for 0.1 s, give the problem's states.

    The states are the problem's rollout of the solver's torques (its own dynamics; FDDP's iterates are
    such rollouts once its gaps are closed): the check does not depend on how far the solver got.
    """
    scenario = flexbase.load_scenario(name)
    problem, pm, x0, p_des = _small_problem(scenario, 0.1, scenario.dt)
    xs, us = initial_guess(pm, x0, p_des, scenario.dt)
    solution = solve(problem, xs, us, 0.0, scenario.dt, 5, False)
    predicted = np.array(problem.rollout(list(solution.tau)))
    plant = make_plant("pinocchio", scenario.robot, scenario.dt, 1)
    x = x0.copy()
    for i, tau in enumerate(solution.tau):
        x = plant.step(x, tau, scenario.dt, plant.params)[0].copy()
        assert np.abs(x - predicted[i + 1]).max() < 1e-6
    assert np.abs(solution.x - predicted).max() < 1e-6 or not solution.converged


@pytest.mark.parametrize("name", ["paper-fast", "xarm7-mount-line", "panda-mount-line"])
def test_node_derivatives_match_finite_differences_of_its_cost_and_step(name):
    """What the solver reads of a node (Crocoddyl's data, written in place) against differences of its calc; on the
    gravity robots with the torque cost about gravity (its cross term Lxu) and the energy's gravity terms."""
    scenario = flexbase.load_scenario(name)
    problem, pm, x0, p_des = _small_problem(scenario, 0.05, 0.01)
    xs, us = initial_guess(pm, x0, p_des, 0.01)
    rng = np.random.default_rng(7)
    _check_node(problem.runningModels[2], problem.runningDatas[2], xs[2] + rng.normal(0.0, 1e-3, xs[2].shape), us[2])
    _check_node(problem.terminalModel, problem.terminalData, xs[-1] + rng.normal(0.0, 1e-3, xs[-1].shape), None)


def _check_node(node, data, x, u):
    """Lx (and for a running node Lu, Lxu, Fx, Fu) of ``node`` at ``x``, ``u`` (off the references, the base moving).

    The node's cost is quadratic in the torque (it is taken at the node's state): its differences in u are exact
    but for rounding, which a step of 1e-2 N m keeps below 1e-9 of Lu (the cost holds the tip's and the base's
    terms too, orders of magnitude above the torque's)."""
    node.calc(data, x, u)
    node.calcDiff(data, x, u)
    Lx = np.array(data.Lx)

    def cost(y, v):
        node.calc(data, y, v)
        return data.cost

    def step(y, v):
        node.calc(data, y, v)
        return np.array(data.xnext)

    assert relative(Lx, central(lambda y: cost(y, u), x)[0]) < 1e-5
    if u is None:
        return
    node.calcDiff(data, x, u)
    Lu, Lxu, Fx, Fu = np.array(data.Lu), np.array(data.Lxu), np.array(data.Fx), np.array(data.Fu)
    assert relative(Lu, central(lambda v: cost(x, v), u, eps=1e-2)[0]) < 1e-6

    def torque_gradient(y):
        node.calc(data, y, u)
        node.calcDiff(data, y, u)
        return np.array(data.Lu)

    gravity = bool(np.any(node.energy.pm.model.gravity.linear))
    assert (np.abs(Lxu).max() > 0) == gravity  # the torque about gravity depends on the configuration
    if gravity:
        assert relative(Lxu, central(torque_gradient, x).T) < 1e-6
    assert relative(Fx, central(lambda y: step(y, u), x)) < 1e-6
    assert relative(Fu, central(lambda v: step(x, v), u)) < 1e-6


SHORT = dict(displacement=[-0.3, 0.0], duration=1.0, settle=0.5)  # paper-3r: 0.3 m in 1 s, then 0.5 s
#: optimal on a grid of 20 ms, 40 iterations at most: a test-sized solve
QUICK = {"ocp_dt": 0.02, "max_iterations": 40.0}


def _states(result):
    return np.hstack([result.xi, result.q, result.vb, result.dq])


def test_optimal_run_costs_no_more_than_any_other_method():
    """Every method's logged run evaluated with the problem's own cost (run_cost, optimal's weights): the optimum's
    closed-loop run reproduces the solver's cost (the policy tracks the optimal motion) and is the lowest.

    The optimum is what FDDP reaches in a few iterations from the floor method's run (pinv): FDDP only
    lowers the cost from there, so the ordering does not hang on convergence; the other methods do not
    minimise this cost (they track the tip to micrometres and leave the base vibrating)."""
    from flexbase.optimal.law import weights

    scenario = flexbase.load_scenario("paper-fast").replace(**SHORT)
    optimum = flexbase.simulate(scenario.replace(controller="optimal", controller_gains=QUICK))
    assert optimum.completed
    summary = optimum.summary()["ocp"]
    setup = Setup.from_run(run_context(scenario))
    dt = summary["dt_s"]
    w = weights(optimum.info.gains, dt)
    cost = run_cost(setup, dt, w, _states(optimum), optimum.tau)
    assert cost == pytest.approx(summary["cost"], rel=0.01)
    assert cost < run_cost(setup, dt, w, *Setup.from_run(run_context(scenario), start=True).start)  # pinv, the start
    costs = {}
    for name, law in flexbase.controllers.controllers().items():
        if name == "optimal" or not law.compiled_function.__module__.startswith("flexbase."):
            continue  # the package's own methods (a test module may register more in this process)
        run = flexbase.simulate(scenario.replace(controller=name))
        if run.completed:
            costs[name] = run_cost(setup, dt, w, _states(run), run.tau)
    assert {"pinv", "pinv-vs", "pinv-bvs-sd-zvd", "mpc"} <= set(costs)
    assert all(cost < other for other in costs.values()), (cost, costs)


def test_optimal_has_less_peak_and_residual_vibration_than_the_recommended_controller_on_paper_fast():
    """paper-fast (1 m in 3 s, 3 s settle), the optimum on a grid of 20 ms after 40 iterations from pinv's run,
    closed loop, against pinv-bvs-sd-zvd (more iterations lower both: the margins do not hang on how far the solver
    got)."""
    scenario = flexbase.load_scenario("paper-fast")
    recommended = flexbase.simulate(scenario.replace(controller="pinv-bvs-sd-zvd")).summary()
    optimum = flexbase.simulate(scenario.replace(controller="optimal", controller_gains=QUICK)).summary()
    assert optimum["completed"]
    assert optimum["peak_base_vibration_m"] < recommended["peak_base_vibration_m"]
    assert optimum["residual_base_vibration_m"] < recommended["residual_base_vibration_m"]


def test_optimal_reports_its_solve_and_reads_it_back_from_a_store(tmp_path):
    """summary.json's ocp holds SPEC section 9's keys (and only declared ones); a second run with the same store
    reads the solution back (the same torques, bit for bit), a changed weight is a new problem."""
    scenario = flexbase.load_scenario("paper-fast").replace(controller="optimal", controller_gains=QUICK, **SHORT)
    first = flexbase.simulate(scenario, store=tmp_path)
    report = first.summary()["ocp"]
    assert {"solver", "iterations", "cost", "solve_time_s"} <= set(report) <= set(OCP_FIELDS)
    assert report["solver"] == "fddp" and report["stored"] is False and report["iterations"] > 0
    again = flexbase.simulate(scenario, store=tmp_path)
    assert again.summary()["ocp"] == {**report, "stored": True}
    np.testing.assert_array_equal(again.tau, first.tau)
    other = flexbase.simulate(scenario.replace(controller_gains={**QUICK, "torque_weight": 2e-4}), store=tmp_path)
    assert other.summary()["ocp"]["stored"] is False and len(list(tmp_path.glob("ocp-*.npz"))) == 2


def test_optimal_within_torque_limits_solves_by_box_fddp():
    """A torque limit that binds: the planned torques keep it (box-FDDP's bounds), the loop's torques stay within it
    and the tip on its path."""
    scenario = flexbase.load_scenario("paper-fast").replace(controller="optimal", controller_gains=QUICK, **SHORT)
    free = flexbase.simulate(scenario)
    limit = 0.7 * np.abs(free.tau).max()
    limited = flexbase.simulate(scenario.replace(torque_limit=limit))
    assert limited.summary()["ocp"]["solver"] == "box-fddp"
    assert np.abs(limited.tau).max() <= limit * (1 + 1e-12)
    assert limited.completed and limited.summary()["max_tip_error_m"] < 1e-3


@pytest.mark.parametrize("plant", ["pinocchio", "mujoco"])
def test_mpc_runs_to_the_end_and_tracks_the_tip(plant):
    """The receding horizon (0.3 s at 100 Hz) closed on either plant: one solve per period, the tip within
    0.1 mm of its reference (pinv holds it to micrometres on this path; the MPC trades some of it for the base)."""
    result = flexbase.simulate(flexbase.load_scenario("paper-fast").replace(controller="mpc", plant=plant, **SHORT))
    summary = result.summary()
    report = summary["ocp"]
    assert result.completed and set(report) <= set(OCP_FIELDS)
    assert report["solves"] == round(result.info.t_total * 100.0) + 1 and report["failed_solves"] == 0
    assert 0.0 < report["solve_time_median_s"] <= report["solve_time_max_s"]
    assert summary["max_tip_error_m"] < 1e-4


def test_the_controller_object_replays_mpc_and_reset_starts_its_horizon_again():
    """flexbase.Controller with mpc: replaying a run's logged states gives its torques bit for bit; after reset the
    same again, while without it the horizon goes on from its last solve (other torques)."""
    scenario = flexbase.load_scenario("paper-fast").replace(controller="mpc", duration=0.3, settle=0.1,
                                                            displacement=[-0.1, 0.0])
    run = flexbase.simulate(scenario)
    ctrl = flexbase.Controller.from_scenario(scenario)

    def replay():
        return np.array([ctrl.step(t, xi, q, vb, dq) for t, xi, q, vb, dq in zip(run.t, run.xi, run.q, run.vb, run.dq)])

    np.testing.assert_array_equal(replay(), run.tau)
    assert not np.array_equal(replay(), run.tau)
    ctrl.reset()
    np.testing.assert_array_equal(replay(), run.tau)
