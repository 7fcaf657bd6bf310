"""Path types other than ``line`` (SPEC section 8): their plans checked against what was asked, and run in the
compiled loop by every controller."""

from __future__ import annotations

import numpy as np
import pytest

from flexbase.controllers import controllers
from flexbase.controllers.trajectory import path_reference
from flexbase.errors import FlexbaseError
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


@pytest.mark.parametrize("controller", sorted(n for n, law in controllers().items()  # the package's (not a test's)
                                              if law.compiled_function.__module__.startswith("flexbase.")))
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


CIRCLE = """robot = "paper-3r"
controller = "{controller}"
settle = 1.0
[initial]
q = [0.0, 0.5, 0.5]
[path]
type = "circle"
center = [{cx}, {cy}]
angle = {angle}
duration = 2.0
[gains]
g_b = 30.0
"""


def _quintic(s):
    """10 s^3 - 15 s^4 + 6 s^5 and its first two derivatives in s, written out here."""
    s = np.clip(s, 0.0, 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4, 60 * s - 180 * s**2 + 120 * s**3


def test_a_circle_plan_is_the_arc_with_quintic_timing():
    """Against the arc written out here: p = c + R (cos(phi0 + theta), sin(phi0 + theta)), theta = angle sigma(t/T),
    its velocity and acceleration by the chain rule: position to 1e-9 m, velocity to 1e-8 m/s, acceleration to
    1e-7 m/s^2 (3e-8 of its peak, 3.5 m/s^2: the quintic Hermite's error, interpolating p, v, a exactly at 38 breaks per
    radian, grows with each derivative taken between them)."""
    center, T = P0 - np.array([0.1, 0.02]), 2.0
    R, phi0 = np.linalg.norm(P0 - center), np.arctan2(*(P0 - center)[::-1])
    for angle in (2 * np.pi, -1.0):
        plan = path_plan("circle", {"center": center, "normal": np.array([0, 0, 1.0]), "angle": angle,
                                    "duration": T}, P0)
        ref = _plain(plan)
        for t in np.linspace(-0.5, T + 0.5, 301):
            s, ds, dds = _quintic(t / T)
            th, dth, ddth = phi0 + angle * s, angle * ds / T, angle * dds / T**2
            e, de = np.array([np.cos(th), np.sin(th)]), np.array([-np.sin(th), np.cos(th)])
            p, v, a = ref(t)
            np.testing.assert_allclose(p, center + R * e, rtol=0, atol=1e-9)
            np.testing.assert_allclose(v, R * dth * de, rtol=0, atol=1e-8)
            np.testing.assert_allclose(a, R * (ddth * de - dth**2 * e), rtol=0, atol=1e-7)


@pytest.mark.parametrize("controller", ["pinv-vs", "pinv-bvs-sd-zvd"])
def test_a_full_circle_is_tracked_and_returns_to_the_start(tmp_path, controller):
    """paper-3r, a full turn of radius 0.1 m in 2 s, back at the start at rest.  pinv-vs: the tip within 0.01 mm of
    the arc.  pinv-bvs-sd-zvd: its desired tip is the arc written out here convolved with the run's impulses
    (the whole path shaped, not a segment), and max_path_error_m that curve's largest distance from the circle
    (the tip tracks it to 1e-6 m): the ZVD impulses span 0.77 s, 40 % of the turn, and cut 7 cm inside it."""
    center, T = P0 - np.array([0.1, 0.0]), 2.0
    run = simulate(_scenario(tmp_path, CIRCLE, controller=controller, cx=center[0], cy=center[1], angle=2 * np.pi))
    summary = run.summary()
    assert run.status == "ok"
    start = run.info.path_start
    np.testing.assert_allclose(run.tip_des[-1], start, rtol=0, atol=1e-12)
    assert np.linalg.norm(run.tip[-1] - start) < 1e-4
    if controller == "pinv-vs":
        assert summary["max_path_error_m"] < 1e-5 and summary["path_end_time_s"] == pytest.approx(T, abs=1e-3)
        return
    _, _, times, amps = setup_run(load_scenario(tmp_path / "s.toml"), compiled=False).ref_p
    R, phi0 = np.linalg.norm(start - center), np.arctan2(*(start - center)[::-1])
    arc = lambda t: center + R * np.stack([np.cos(phi0 + 2 * np.pi * _quintic(t / T)[0]),  # noqa: E731
                                           np.sin(phi0 + 2 * np.pi * _quintic(t / T)[0])], axis=1)
    shaped = sum(A * arc(run.t - tj) for tj, A in zip(times, amps))
    np.testing.assert_allclose(run.tip_des, shaped, rtol=0, atol=1e-9)
    inside = np.abs(np.linalg.norm(shaped - center, axis=1) - R).max()
    assert inside > 0.05 and summary["max_path_error_m"] == pytest.approx(inside, abs=1e-6)


def _line_samples(p0, d, T, times, rates):
    """A CSV of the quintic line p0 + sigma(t/T) d at ``times``, written out here, with its v_*, a_* columns when
    ``rates``."""
    s, ds, dds = _quintic(times / T)
    cols = {"t": times, "p_x": p0[0] + s * d[0], "p_y": p0[1] + s * d[1]}
    if rates:
        cols |= {"v_x": ds * d[0] / T, "v_y": ds * d[1] / T, "a_x": dds * d[0] / T**2, "a_y": dds * d[1] / T**2}
    return "\n".join([",".join(cols)] + [",".join(repr(float(c[i])) for c in cols.values()) for i in
                                         range(len(times))]) + "\n"


@pytest.mark.parametrize("rates", [True, False], ids=["with-v-a", "positions-only"])
def test_a_trajectory_file_of_a_lines_samples_runs_as_the_line(tmp_path, rates):
    """Samples of paper-fast's quintic line (0.1 m in 0.3 s): the quintic Hermite through p, v, a at 7 samples, or
    the degree-5 spline at rest at both ends through p at 16, is that same quintic (a degree-5 polynomial is its own
    interpolant, and the spline's end conditions are the line's), so the run's torques are the line's to rounding
    (1e-9 N m of ~3 N m: the polynomial's coefficients re-expanded about each break).  The file is found next to
    the scenario."""
    line = load_scenario("paper-fast").replace(displacement=[-0.1, 0.0], duration=0.3, settle=0.2, G_b=30.0)
    line_run = simulate(line)
    p0, d, T = line_run.info.path_start, np.array([-0.1, 0.0]), 0.3
    (tmp_path / "traj.csv").write_text(_line_samples(p0, d, T, np.linspace(0.0, T, 7 if rates else 16), rates))
    (tmp_path / "s.toml").write_text('robot = "paper-3r"\nsettle = 0.2\n[initial]\nq = [0.0, 0.5, 0.5]\n[path]\n'
                                     'type = "trajectory"\nfile = "traj.csv"\n[gains]\ng_b = 30.0\n')
    scenario = load_scenario(tmp_path / "s.toml")
    assert scenario.duration == T and scenario.t_total == line.t_total
    run = simulate(scenario)
    assert np.abs(line_run.tau).max() > 1.0
    np.testing.assert_allclose(run.tau, line_run.tau, rtol=0, atol=1e-9)
    np.testing.assert_allclose(run.tip_des, line_run.tip_des, rtol=0, atol=1e-12)
    assert run.summary()["path_end_time_s"] == line_run.summary()["path_end_time_s"] == T


def test_a_3d_circle_must_start_on_its_plane():
    """The start within 1 mm of the plane through center normal to normal (a 3-D task); the arc then turns the
    start about that axis (right-hand rule) and keeps its distance from the centre."""
    p0, center, normal = np.array([0.4, 0.0, 0.5]), np.array([0.3, 0.0, 0.5]), np.array([0.0, 0.0, 1.0])
    with pytest.raises(FlexbaseError, match=r"path\.center: the tip's start is 2\.00 mm off the circle's plane"):
        path_plan("circle", {"center": center - [0, 0, 2e-3], "normal": normal, "angle": 1.0, "duration": 1.0}, p0)
    plan = path_plan("circle", {"center": center + [0, 0, 5e-4], "normal": normal, "angle": np.pi / 2,
                                "duration": 1.0}, p0)
    np.testing.assert_allclose(plan(np.array([1.0]))[0], [0.3, 0.1, 0.5], rtol=0, atol=1e-12)  # +x turned to +y
    radii = np.linalg.norm(plan(np.linspace(0, 1, 50)) - [0.3, 0.0, 0.5], axis=1)
    np.testing.assert_allclose(radii, 0.1, rtol=0, atol=1e-11)  # the interpolation's 1e-10 of the radius


def test_the_shipped_path_scenarios_are_in_the_reproduction_report(tmp_path):
    """``flexbase reproduce``'s section on other paths: paper-3r-circle and paper-3r-trajectory with the paper's
    controller, none and the recommended one, each row the run's own summary, each tip tracked to 0.01 mm."""
    import json

    from flexbase.analysis.reproduce import PATH_CONTROLLERS, PATHS, reproduce

    report = reproduce(tmp_path, controllers=(), scenarios=(), beyond=(), real=(), progress=False).read_text()
    section = report[report.index("## Other paths"):]
    for name in PATHS:
        assert f"### {name}" in section and (tmp_path / name / "base_deflection.png").stat().st_size > 10_000
        for ctrl in PATH_CONTROLLERS:
            summary = json.loads((tmp_path / name / ctrl / "summary.json").read_text())
            assert summary["completed"] and summary["scenario"] == name and summary["controller"] == ctrl
            assert f"| {ctrl} | True | {summary['t_end']:.3f} | {1e3 * summary['peak_base_deflection_m']:.3f} |" in \
                section
            assert summary["max_tip_error_m"] < 1e-5
