"""The paper's qualitative results, asserted on the closed loop (SPEC sections 3-5, issue 2)."""

import numpy as np
import pytest

from flexbase.loop.scenario import load_scenario
from flexbase.loop.simulate import simulate


@pytest.fixture(scope="module")
def runs():
    cache = {}

    def get(name, controller, plant="pinocchio"):
        key = (name, controller, plant)
        if key not in cache:
            cache[key] = simulate(load_scenario(name).replace(controller=controller, plant=plant))
        return cache[key]

    return get


def test_slow_pinv_vs_crosses_the_singularity_once_half_way(runs):
    r = runs("paper-slow", "pinv-vs")
    s = r.summary()
    assert s["completed"] and s["t_end"] == pytest.approx(12.0)
    assert s["max_tip_error_m"] < 1e-4  # well under 1 mm
    crossings = s["singularity_crossings_s"]
    assert len(crossings) == 1 and 3.5 < crossings[0] < 6.0  # the paper: at around 5 s of a 9 s path
    off = s["vs_off_intervals_s"]
    assert len(off) == 1 and off[0][0] <= crossings[0] <= off[0][1] + 1e-3
    assert off[0][1] - off[0][0] < 0.1  # off only briefly


def test_extended_jacobian_does_not_get_through(runs):
    ok = runs("paper-slow", "pinv-vs").summary()
    r = runs("paper-slow", "extended-jacobian")
    s = r.summary()
    assert (not s["completed"]) or s["max_joint_speed_rad_s"] > 20 * ok["max_joint_speed_rad_s"]
    if not s["completed"]:
        assert s["status"] == "diverged" and s["message"]
        assert s["t_end"] < 12.0
        # it blows up at an algorithmic singularity of its own path
        assert min(abs(s["t_end"] - c) for c in s["singularity_crossings_s"]) < 0.05


def test_report_shows_a_rounding_sensitive_divergence_as_a_window(runs):
    """paper-fast's extended-jacobian diverges after its second det J_vs sign change at a time that the last bits of
    its start move (a second CPU rounds differently): the report gives the window of ends and the shared sign changes,
    dashes for what follows the divergence.  paper-slow's divergence is reproducible and keeps its digits."""
    from flexbase.analysis.reproduce import SENSITIVE, robust

    fast = load_scenario("paper-fast").replace(controller="extended-jacobian")
    result = runs("paper-fast", "extended-jacobian")
    summary = result.summary()
    shown = robust(fast, result, summary)
    low, high = (float(v) for v in shown["t_end"].split(" ")[0].split("–"))
    assert not shown["completed"] and low <= round(summary["t_end"], 2) <= high and high - low > 0.01
    assert all(shown[key] == "–" for key in SENSITIVE if key in summary)
    shared = shown["singularity_crossings_s"].removesuffix(", then rounding-sensitive").split(", ")
    assert len(shared) >= 2 and [f"{t:.3f}" for t in summary["singularity_crossings_s"][: len(shared)]] == shared
    assert max(float(t) for t in shared) < low  # what every run shares happens before any of them diverges
    slow = load_scenario("paper-slow").replace(controller="extended-jacobian")
    result = runs("paper-slow", "extended-jacobian")
    assert robust(slow, result, result.summary()) == result.summary()
    done = runs("paper-slow", "pinv-vs")
    assert robust(load_scenario("paper-slow"), done, done.summary()) == done.summary()


def test_fast_motion_deflects_more_and_pinv_vs_leaves_less_residual_than_pinv(runs):
    slow = runs("paper-slow", "pinv-vs").summary()
    fast = runs("paper-fast", "pinv-vs").summary()
    plain = runs("paper-fast", "pinv").summary()
    assert fast["completed"] and plain["completed"]
    assert fast["peak_base_deflection_m"] > 5 * slow["peak_base_deflection_m"]
    assert fast["residual_base_deflection_m"] < 0.5 * plain["residual_base_deflection_m"]
    # the peak is around the singularity
    r = runs("paper-fast", "pinv-vs")
    t_peak = r.t[np.argmax(np.abs(r.xi[:, 0]))]
    assert abs(t_peak - fast["singularity_crossings_s"][0]) < 0.5


def test_vibration_suppression_adds_damping_to_the_base_after_the_path(runs):
    """Once the tip holds still, |xi| decays faster with the suppression term than without it."""
    vs, plain = runs("paper-fast", "pinv-vs"), runs("paper-fast", "pinv")
    window = (vs.t > 3.0)
    envelope = lambda r: np.abs(r.xi[window, 0])  # noqa: E731
    assert envelope(vs)[-1000:].max() < envelope(plain)[-1000:].max()


def test_mujoco_plant_gives_the_same_peak_deflection(runs):
    ours = runs("paper-fast", "pinv-vs").summary()
    theirs = runs("paper-fast", "pinv-vs", plant="mujoco").summary()
    assert theirs["completed"]
    assert theirs["peak_base_deflection_m"] == pytest.approx(ours["peak_base_deflection_m"], rel=0.01)


def test_measured_base_acceleration_still_tracks():
    """A one-sample-old base acceleration instead of the model's: still sub-millimetre tracking on the slow path."""
    r = simulate(load_scenario("paper-slow").replace(base_acceleration="measured"))
    s = r.summary()
    assert s["completed"] and s["max_tip_error_m"] < 1e-3


def test_plant_holds_each_torque_over_its_step():
    """Re-integrate single steps independently (scipy's adaptive RK45 at tight tolerance, Pinocchio's ABA) from the
    logged state with the logged torque held: the next logged state must follow, at a 500 Hz control rate."""
    from scipy.integrate import solve_ivp

    from flexbase.dynamics.pinocchio import build_pinocchio, pinocchio_forward

    scenario = load_scenario("paper-fast").replace(control_rate=500.0, settle=0.0)
    r = simulate(scenario)
    assert np.allclose(np.diff(r.t), 2e-3) and len(r.t) == 1501
    pm = build_pinocchio(scenario.robot)
    states = np.hstack([r.xi, r.q, r.vb, r.dq])
    for i in (0, 400, 700, 1200):
        rhs = lambda t, x, tau=r.tau[i]: np.concatenate([x[4:], pinocchio_forward(x, tau, pm)])  # noqa: E731
        sol = solve_ivp(rhs, (0.0, 2e-3), states[i], rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(sol.y[:, -1], states[i + 1], rtol=0, atol=1e-9)
