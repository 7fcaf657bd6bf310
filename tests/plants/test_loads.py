"""Disturbances and payloads (SPEC section 8, issue 17 item 3) on real robots under gravity, in both plants: the
plants agree, a payload moves the base's equilibrium by m g / K on a translational mount axis, and a short pulse
changes the whole system's momentum by its impulse (Pinocchio's centroidal momentum of the logged states)."""

import numpy as np
import pinocchio as pin
import pytest

from flexbase.dynamics.pinocchio import build_pinocchio
from flexbase.loop.scenario import load_scenario
from flexbase.loop.simulate import simulate

G = 9.81
#: A short stretch of the shipped xarm7-mount line: 0.05 m in 0.3 s, then 0.5 s at rest.
XARM = dict(duration=0.3, settle=0.5, displacement=np.array([0.0, 0.05, 0.0]))


def _xarm(**changes):
    return load_scenario("xarm7-mount-line").replace(**{**XARM, **changes})


def _panda(**changes):
    return load_scenario("panda-mount-line").replace(duration=0.3, settle=0.4,
                                                     displacement=np.array([1e-4, 0.0, 0.0]), **changes)


LOADS = dict(
    disturbances=[{"on": "base", "force": [30.0, 0.0, 0.0, 5.0], "start": 0.1, "duration": 0.02},
                  {"on": "tip", "force": [0.0, -20.0, 10.0], "start": 0.35, "duration": 0.03}],
    payloads=[{"mass": 1.2, "com": [0.0, 0.02, 0.06], "inertia": [2e-3, 3e-3, 4e-3], "attach": 0.2,
               "release": 0.6, "known": True},
              {"mass": 0.5, "com": [0.01, 0.0, 0.03], "attach": 0.25, "known": False}],
)


@pytest.fixture(scope="module")
def loaded_runs():
    """The xarm7 line with two pulses and two payloads (one unknown to the controller), on both plants, and
    without the loads."""
    s = _xarm(**LOADS)
    return {plant: simulate(s.replace(plant=plant)) for plant in ("pinocchio", "mujoco")}, simulate(_xarm())


def test_both_plants_carry_the_same_disturbances_and_payloads(loaded_runs):
    runs, bare = loaded_runs
    p, m = runs["pinocchio"], runs["mujoco"]
    assert p.status == m.status == "ok"
    # the loads matter: the base moves about 1 cm away from the unloaded run ...
    assert np.max(np.abs(p.xi - bare.xi)) > 1e-3
    # ... and both plants (RK4 of the same dynamics at the same step; MuJoCo's tip force is xfrc_applied on a body
    # at the tip point, its payloads bodies welded at the tip whose mass is set at attach) agree to rounding
    for name in ("xi", "q", "vb", "dq"):
        assert np.max(np.abs(getattr(p, name) - getattr(m, name))) < 1e-9, name
    assert np.max(np.abs(p.tau - m.tau)) < 1e-7  # N m, from gains of 2e4


@pytest.mark.parametrize("plant", ["pinocchio", "mujoco"])
def test_a_payload_carried_from_the_start_moves_the_equilibrium_by_m_g_over_k(plant):
    """panda-mount's z axis (the third, under x and y: world z) carries the whole weight above it, so a payload of
    mass m moves its equilibrium by -m g / K_z whatever the arm's posture; started there the base stays."""
    mass, K_z = 1.5, 8000.0
    bare = _panda(plant=plant)
    loaded = _panda(plant=plant, payloads=[{"mass": mass, "com": [0.0, 0.03, 0.08], "inertia": [1e-3, 1e-3, 1e-3]}])
    shift = loaded.xi_eq - bare.xi_eq
    assert shift[2] == pytest.approx(-mass * G / K_z, rel=1e-9)
    assert abs(shift[3]) > 1e-5  # the payload's moment also tilts the mount about y (no analytic value: posture)
    r = simulate(loaded)
    assert r.status == "ok"
    # at rest at the loaded equilibrium, the plant's payload holds the base there: it moves far less than the shift
    assert np.max(np.abs(r.xi[:, 2] - loaded.xi_eq[2])) < 0.02 * mass * G / K_z
    # the same run whose controller does not know the payload: the plant still carries it (same start), the
    # controller's gravity compensation misses m g, so the tip sags
    unknown = simulate(loaded.replace(payloads=[{"mass": mass, "com": [0.0, 0.03, 0.08], "known": False}]))
    assert np.max(np.abs(unknown.tip - r.tip)) > 1e-4


def _momentum(robot, xi, q, vb, dq):
    """The whole system's linear momentum (T, 3) [N s] at the logged states, by Pinocchio's centroidal momentum."""
    pm = build_pinocchio(robot)
    out = []
    for state in zip(xi, q, vb, dq, strict=True):
        pin.computeCentroidalMomentum(pm.model, pm.data, np.concatenate(state[:2]), np.concatenate(state[2:]))
        out.append(pm.data.hg.linear.copy())
    return np.array(out)


@pytest.mark.parametrize("plant", ["pinocchio", "mujoco"])
@pytest.mark.parametrize("on, force, axis", [("base", [40.0, 0.0, 0.0, 0.0], 0), ("tip", [0.0, 30.0, 0.0], 1)])
def test_a_short_pulse_changes_the_momentum_by_its_impulse(plant, on, force, axis):
    """xarm7-mount's x and y axes are the first two mount joints (world x and y): along them the only external
    forces on the whole robot are the mount's spring and damper and the pulse (gravity is along z, the joint torques
    are internal), so p(t1) - p(t0) = F N dt - integral of (K xi + D vb) over [t0, t1]."""
    start, steps = 0.2, 10
    s = _xarm(plant=plant, disturbances=[{"on": on, "force": force, "start": start, "duration": steps * 1e-3}])
    r = simulate(s)
    assert r.status == "ok"
    i0 = int(round(start / s.dt))
    i1 = i0 + steps
    assert r.t[i0] == pytest.approx(start) and r.t[1] - r.t[0] == pytest.approx(s.dt)
    p = _momentum(s.robot, r.xi[i0:i1 + 1], r.q[i0:i1 + 1], r.vb[i0:i1 + 1], r.dq[i0:i1 + 1])
    spring = -(s.robot.K_b[axis, axis] * r.xi[i0:i1 + 1, axis] + s.robot.D_b[axis, axis] * r.vb[i0:i1 + 1, axis])
    impulse = force[axis] * steps * s.dt
    change = p[-1, axis] - p[0, axis]
    expected = impulse + np.trapezoid(spring, dx=s.dt)
    # the trapezoid's error over 10 ms of the smooth spring force is O(dt^2): 1e-4 of the impulse or less here
    assert change == pytest.approx(expected, abs=1e-3 * impulse)


def test_xarm7_mount_knock_the_recommended_controller_damps_a_knock_on_the_base():
    """The shipped knock (100 N for 20 ms on the mount's x, the tip held still by a hold path): both plants agree,
    the recommended controller leaves under 1 % of pinv's residual vibration, and pinv's undamped self-motion drifts
    joint 2 out of its URDF range (reported in joint_limits) while the recommended controller's stays inside."""
    s = load_scenario("xarm7-mount-knock")
    assert s.controller == "pinv-bvs-sd-zvd" and s.path_type == "hold" and len(s.disturbances) == 1
    rec = {plant: simulate(s.replace(plant=plant)) for plant in ("pinocchio", "mujoco")}
    pinv = simulate(s.replace(controller="pinv"))
    assert np.max(np.abs(rec["pinocchio"].xi - rec["mujoco"].xi)) < 1e-9
    damped, undamped = rec["pinocchio"].summary(), pinv.summary()
    assert undamped["residual_base_vibration_m"] > 5e-3  # the knock rings on without vibration suppression
    assert damped["residual_base_vibration_m"] < 0.01 * undamped["residual_base_vibration_m"]
    assert damped["max_tip_error_m"] < 1e-4 and undamped["max_tip_error_m"] < 1e-4
    assert undamped["joint_limits"]["position_violations"]["joint2"] > 0
    assert not any(damped["joint_limits"]["position_violations"].values())


def test_panda_mount_waypoints_picks_at_the_pick_point_and_the_payload_moves_the_equilibrium_by_m_g_over_k():
    """The shipped pick and place (the recommended controller, a known 1 kg part attached at the second waypoint and
    released at the fourth): every waypoint passed within 1 mm; the tip at the pick and place points (the file's
    second and fourth) when the part is attached and released; at rest after the path, the base's vertical
    coordinate averaged over the last second is at the start's equilibrium once the part is released, and
    m g / K_z lower when it is carried to the end (the mount's z carries the whole weight, whatever the posture);
    pinv, without vibration suppression, leaves more residual vibration."""
    s = load_scenario("panda-mount-waypoints")
    assert s.controller == "pinv-bvs-sd-zvd" and s.path_type == "waypoints" and len(s.payloads) == 1
    part = s.payloads[0]
    assert part.known and part.release is not None
    points = np.asarray(s.path_keys["points"])
    released = simulate(s)
    held = simulate(s.replace(payloads=[{"mass": part.body.mass, "com": part.body.com.tolist(),
                                         "inertia": part.body.inertia.tolist(), "attach": part.attach,
                                         "known": True}]))
    pinv = simulate(s.replace(controller="pinv"))
    summary = released.summary()
    assert summary["status"] == "ok"
    assert max(summary["waypoint_errors_m"]) < 1e-3
    for when, point in ((part.attach, points[1]), (part.release, points[3])):
        assert np.linalg.norm(released.tip[int(round(when / s.dt))] - point) < 1e-3
    z = s.robot.mount.axes.index("z")
    K_z = s.robot.K_b[z, z]

    def rest_z(r):
        return np.mean(r.xi[r.t >= r.t[-1] - 1.0, z]) - s.xi_eq[z]

    shift = part.body.mass * G / K_z  # 1.23 mm; the residual vibration about it is ~1 mm peak, averaged over 2 periods
    assert abs(rest_z(released)) < 0.1 * shift
    assert rest_z(held) == pytest.approx(-shift, rel=0.1)
    assert summary["residual_base_vibration_m"] < 0.5 * pinv.summary()["residual_base_vibration_m"]
