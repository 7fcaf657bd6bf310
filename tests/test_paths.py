"""Path types other than ``line`` (SPEC section 8): their plans checked against what was asked, and run in the
compiled loop by every controller."""

from __future__ import annotations

import numpy as np
import pytest

from flexbase.controllers import controllers
from flexbase.controllers.trajectory import path_reference
from flexbase.loop.paths import path_plan
from flexbase.loop.scenario import load_scenario
from flexbase.loop.setup import setup_run
from flexbase.loop.simulate import simulate

#: paper-3r's tip at initial.q = [0, 0.5, 0.5], the base at rest [m].
P0 = np.array([0.77133523, 0.31212186])
WAYPOINTS = """robot = "paper-3r"
controller = "{controller}"
settle = {settle}
[initial]
q = [0.0, 0.5, 0.5]
[path]
type = "waypoints"
points = [[0.72, 0.32], [0.67, 0.31]]  # near paper-fast's line: clear of det J_vs = 0
times = [0.3, 0.6]
[gains]
g_b = 30.0
"""
HOLD = """robot = "paper-3r"
controller = "{controller}"
settle = 1.0
[initial]
q = [0.0, 0.5, 0.5]
vb = [0.005]
[path]
type = "hold"
duration = 2.0
[gains]
g_b = 30.0
"""


def _scenario(tmp_path, text, **keys):
    path = tmp_path / "s.toml"
    path.write_text(text.format(**keys))
    return load_scenario(path)


def _plain(plan):
    """The compiled reference of a plan as the loop evaluates it: t -> (p, v, a)."""
    params = (plan.breaks, plan.coeffs, np.zeros(1), np.ones(1))
    return lambda t: path_reference(t, np.zeros(2), None, 1, params)[:3]


def test_a_waypoints_plan_passes_every_point_at_its_time_c2_at_rest_at_both_ends():
    """Against what was asked, not against the spline: the points at their times, rest at t = 0 and the last
    time, and the compiled velocity and acceleration the central differences of its position (h = 1e-5 s: the
    error h^2 / 6 |p'''| is below 1e-8 for |p'''| < 600 m/s^3), continuous across every break."""
    points = np.array([[0.6, 0.5], [0.3, 0.2], [0.1, 0.4], [0.2, 0.5]])
    times = np.array([0.7, 1.5, 2.0, 3.2])
    plan = path_plan("waypoints", {"points": points, "times": times}, P0)
    ref = _plain(plan)
    for t, w in zip([0.0, *times], [P0, *points]):
        np.testing.assert_allclose(ref(t)[0], w, rtol=0, atol=1e-12)
    for t in (0.0, times[-1], times[-1] + 1.0):
        np.testing.assert_allclose(np.concatenate(ref(t)[1:]), 0.0, atol=1e-9)
    np.testing.assert_allclose(ref(-1.0)[0], P0, rtol=0, atol=1e-15)  # before the start: at the start
    h = 1e-5
    for t in np.linspace(0.01, times[-1] - 0.01, 97):
        p_plus, v_plus, _ = ref(t + h)
        p_minus, v_minus, _ = ref(t - h)
        _, v, a = ref(t)
        np.testing.assert_allclose((p_plus - p_minus) / (2 * h), v, rtol=0, atol=1e-7)
        np.testing.assert_allclose((v_plus - v_minus) / (2 * h), a, rtol=0, atol=1e-6)
    assert np.abs(ref(0.35)[1]).max() > 0.1  # it moves
    for b in plan.breaks[1:-1]:  # C2: p, v, a the same on both sides of every break (to 1e-9 s)
        for left, right in zip(ref(b - 1e-9), ref(b + 1e-9)):
            np.testing.assert_allclose(left, right, rtol=0, atol=1e-6)


@pytest.mark.parametrize("controller", sorted(controllers()))
def test_every_controller_passes_every_waypoint_within_1_mm(tmp_path, controller):
    """The compiled loop on paper-3r: each waypoint within 1 mm of where the tip is when the reference passes it
    (summary ``waypoint_errors_m``).  The reference passes the last one at rest at its time (the plan), or later
    by the shaper's duration (input-shaped) or the warped timing's lag (replanned).  The run ends 0.5 s after the
    path (1.2 s for the shaped ones, whose last impulse comes 0.77 s after it): extended-jacobian, rns and
    singularity-consistent diverge later on paper-3r after any motion, a line's too (self-motion drift)."""
    shaped = controller in ("pinv-zv", "pinv-zvd", "pinv-bvs-sd-zvd")
    run = simulate(_scenario(tmp_path, WAYPOINTS, controller=controller, settle=1.2 if shaped else 0.5))
    assert run.status == "ok"
    summary = run.summary()
    errors = summary["waypoint_errors_m"]
    assert len(errors) == 2 and all(e is not None and e < 1e-3 for e in errors), errors
    end, delay = summary["path_end_time_s"], run.info.reference_delay
    assert end is not None and 0.6 - 1e-9 <= end <= 0.6 + delay + run.info.dt + 1e-9  # its first sample there
    if delay == 0:
        assert end == pytest.approx(0.6)
    np.testing.assert_allclose(run.tip_des[-1], [0.67, 0.31], rtol=0, atol=1e-12)  # at rest at the last point


@pytest.mark.parametrize("controller", ["pinv-zvd", "pinv-bvs-sd-zvd"])
def test_a_shaped_reference_passes_the_waypoints_at_their_time_plus_the_shapers_mean_delay(tmp_path, controller):
    """The whole plan convolved with the impulses, planned for them: the reference itself (not the tip) passes each
    inner waypoint at t_i + sum_j A_j t_j and rests at the last one from t_N + t_J on, where the plan made
    without the shaper (convolved all the same) misses the inner one by millimetres."""
    from flexbase.controllers.gain_rule import modes_at_start
    from flexbase.controllers.input_shaping import impulses

    scenario = _scenario(tmp_path, WAYPOINTS, controller=controller, settle=1.2)
    run = setup_run(scenario, compiled=False)
    breaks, coeffs, times, amps = run.ref_p
    shaped = lambda t: path_reference(t, np.zeros(2), None, 1, run.ref_p)[0]  # noqa: E731
    delta = float(amps @ times)
    assert delta > 0.05 and run.info.reference_delay == times[-1]
    np.testing.assert_allclose(shaped(0.3 + delta), [0.72, 0.32], rtol=0, atol=1e-9)
    for t in (0.6 + times[-1], 0.6 + times[-1] + 0.5):
        np.testing.assert_allclose(shaped(t), [0.67, 0.31], rtol=0, atol=1e-12)
    naive = (run.info.plan.breaks, run.info.plan.coeffs, times, amps)
    assert np.linalg.norm(path_reference(0.3 + delta, np.zeros(2), None, 1, naive)[0] - [0.72, 0.32]) > 1e-3
    # the impulses are those of the start's lowest base mode (pinv-bvs-sd-zvd) or every mode (pinv-zvd; k = 1)
    modes = modes_at_start(run.model, run.x0, scenario.robot.K_b, scenario.robot.D_b, 1)
    expected = impulses("zvd", modes.omega[:1], modes.zeta0[:1])
    np.testing.assert_allclose(times, expected[0]), np.testing.assert_allclose(amps, expected[1])


def test_hold_keeps_the_tip_still_while_vibration_suppression_damps_the_base(tmp_path):
    """An initial base velocity (0.005 m/s, a 0.4 mm swing), the tip held: its reference is the start itself (for
    the shaped controller too: a constant convolved with impulses summing to 1) and the tip stays within 0.1 mm of
    it; the paper's vibration suppression (pinv-vs) and the reaction null space (rns) leave a tenth of the base
    vibration of pinv (none: only the base's own damping acts), pinv-bvs-sd-zvd a half.  (At 0.05 m/s pinv-vs
    and rns diverge: the self-motion the swing asks for crosses det J_vs = 0.)"""
    summaries = {}
    for controller in ("pinv", "pinv-vs", "rns", "pinv-bvs-sd-zvd"):
        run = simulate(_scenario(tmp_path, HOLD, controller=controller))
        assert run.status == "ok"
        np.testing.assert_allclose(run.tip_des, np.broadcast_to(run.info.path_start, run.tip_des.shape), atol=1e-15)
        summaries[controller] = s = run.summary()
        assert s["max_path_error_m"] == pytest.approx(np.linalg.norm(run.tip - run.info.path_start, axis=1).max())
        assert s["max_path_error_m"] < 1e-4 and s["path_end_time_s"] == 2.0 and s["waypoint_errors_m"] == []
    passive = summaries["pinv"]["residual_base_vibration_m"]
    assert summaries["pinv"]["peak_base_deflection_m"] > 3e-4 and passive > 1e-4  # the base swings and rings on
    assert summaries["pinv-vs"]["residual_base_vibration_m"] < 0.1 * passive
    assert summaries["rns"]["residual_base_vibration_m"] < 0.1 * passive
    assert summaries["pinv-bvs-sd-zvd"]["residual_base_vibration_m"] < 0.5 * passive


def test_a_real_arm_under_gravity_passes_its_waypoints(tmp_path):
    """xarm7-mount (7 joints on a 4-axis mount, gravity on, started at the base's static equilibrium) with the
    recommended controller: every waypoint within 1 mm, the shaped reference resting at the last one."""
    (tmp_path / "s.toml").write_text(
        'robot = "xarm7-mount"\ncontroller = "pinv-bvs-sd-zvd"\nsettle = 1.5\n[initial]\n'
        "q = [0.0, -0.3, 0.0, 0.9, 0.0, 1.2, 0.0]\n[path]\ntype = \"waypoints\"\n"
        "points = [[0.36, 0.08, 0.44], [0.32, 0.18, 0.48], [0.29, 0.25, 0.51]]\ntimes = [0.8, 1.6, 2.4]\n"
        "[gains]\nb_b_threshold = 1.0e6\n"
    )
    scenario = load_scenario(tmp_path / "s.toml")
    assert np.any(scenario.robot.gravity) and np.any(scenario.xi0 != 0)
    run = simulate(scenario)
    summary = run.summary()
    assert run.status == "ok"
    assert all(e is not None and e < 1e-3 for e in summary["waypoint_errors_m"]), summary["waypoint_errors_m"]
    np.testing.assert_allclose(run.tip_des[-1], [0.29, 0.25, 0.51], rtol=0, atol=1e-12)
    assert 2.4 < summary["path_end_time_s"] <= 2.4 + run.info.reference_delay + run.info.dt + 1e-9
