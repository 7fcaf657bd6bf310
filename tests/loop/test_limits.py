"""Joint limits (SPEC section 8, issue 17 item 4) on the Panda under gravity: read from the unmodified URDF (checked
with an XML parser), reported in summary.json's joint_limits, torque = "urdf" saturating, on_violation = "stop"
ending the run with exit 3, and qp-vs keeping a position and a speed limit that pinv runs through."""

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from conftest import ROOT

from flexbase import cli
from flexbase.controllers import get_controller
from flexbase.loop.scenario import load_scenario
from flexbase.loop.simulate import simulate
from flexbase.robots.build import joint_limits
from flexbase.robots.schema import example_robot_data_urdf, load_robot

DATA = ROOT / "src" / "flexbase" / "data"
#: The Panda's wrist joint 6 narrowed (start 1.5707 rad): pinv's line takes it to 2.57 rad at 0.77 rad/s.
Q6_RANGE, DQ6_MAX = (1.3, 1.9), 0.4


def _urdf_limits(path, names):
    """(lower, upper, velocity, effort) of each joint in ``names``, read here with ElementTree."""
    joints = {j.get("name"): j for j in ET.parse(path).getroot().findall("joint")}  # not a <transmission>'s
    return np.array([[float(joints[n].find("limit").get(key)) for key in ("lower", "upper", "velocity", "effort")]
                     for n in names])


@pytest.mark.parametrize("robot, urdf", [("panda-mount", "panda"), ("xarm7-mount", "xarm7")])
def test_the_limits_are_the_urdf_s(robot, urdf):
    r = load_robot(robot)
    limits = joint_limits(r)
    assert len(limits.names) == r.n
    expected = _urdf_limits(example_robot_data_urdf(urdf), limits.names)
    np.testing.assert_array_equal(limits.position, expected[:, :2])
    np.testing.assert_array_equal(limits.velocity, expected[:, 2])
    np.testing.assert_array_equal(limits.effort, expected[:, 3])


def test_a_planar_preset_has_none():
    limits = joint_limits(load_robot("paper-3r"))
    assert np.all(np.isinf(limits.position)) and np.all(np.isinf(limits.velocity)) and np.all(np.isinf(limits.effort))


@pytest.fixture(scope="module")
def narrowed(tmp_path_factory):
    """A scenario file: panda-mount's line of 0.35 m in 2 s on the Panda whose joint 6 has the range Q6_RANGE and
    the speed limit DQ6_MAX (the URDF otherwise unmodified)."""
    folder = tmp_path_factory.mktemp("narrowed")
    root = ET.parse(example_robot_data_urdf("panda")).getroot()
    limit = next(j for j in root.iter("joint") if j.get("name") == "panda_joint6").find("limit")
    limit.set("lower", str(Q6_RANGE[0]))
    limit.set("upper", str(Q6_RANGE[1]))
    limit.set("velocity", str(DQ6_MAX))
    (folder / "panda.urdf").write_text(ET.tostring(root, encoding="unicode"))
    robot = (DATA / "robots" / "panda-mount.toml").read_text()
    (folder / "robot.toml").write_text(robot.replace('"example-robot-data:panda"', '"panda.urdf"'))
    scenario = (DATA / "scenarios" / "panda-mount-line.toml").read_text()
    scenario = (scenario.replace('robot = "panda-mount"', 'robot = "robot.toml"')
                .replace("displacement = [0.2, -0.2, -0.1]", "displacement = [0.35, 0.0, 0.1]")
                .replace("settle = 2.0", "settle = 0.5"))
    (folder / "s.toml").write_text(scenario)
    return folder / "s.toml"


@pytest.fixture(scope="module")
def limited_runs(narrowed):
    s = load_scenario(narrowed)
    return s, {c: simulate(s.replace(controller=c)) for c in ("pinv", "qp-vs")}


def test_summary_joint_limits_count_the_logged_samples_outside(limited_runs):
    s, runs = limited_runs
    r = runs["pinv"]
    assert r.status == "ok"  # report: the run goes on
    jl = r.summary()["joint_limits"]
    assert set(jl) == {"position_violations", "velocity_violations", "min_position_margin_rad"}
    names = joint_limits(s.robot).names
    assert set(jl["position_violations"]) == set(names)  # the Panda: every joint has limits
    q6, dq6 = r.q[:, 5], r.dq[:, 5]
    outside = (q6 < Q6_RANGE[0]) | (q6 > Q6_RANGE[1])
    assert outside.sum() > 1000  # pinv leaves the range for more than a second
    assert jl["position_violations"]["panda_joint6"] == pytest.approx(outside.sum() * s.dt)
    assert jl["velocity_violations"]["panda_joint6"] == pytest.approx((np.abs(dq6) > DQ6_MAX).sum() * s.dt)
    assert jl["min_position_margin_rad"]["panda_joint6"] == pytest.approx(min(q6.min() - Q6_RANGE[0],
                                                                                Q6_RANGE[1] - q6.max()))
    assert jl["position_violations"]["panda_joint1"] == 0.0  # the unchanged joints stay inside the URDF's ranges


def test_qp_vs_keeps_the_position_and_speed_limits_that_pinv_runs_through(limited_runs):
    s, runs = limited_runs
    pinv, qp = runs["pinv"], runs["qp-vs"]
    assert pinv.status == qp.status == "ok"
    assert pinv.q[:, 5].max() > Q6_RANGE[1] + 0.5 and np.abs(pinv.dq[:, 5]).max() > 1.5 * DQ6_MAX
    # the velocity damper (rate 4 k_l toward min(dq_max, k_l (q_max - q))) stops joint 6 at its upper limit ...
    assert Q6_RANGE[0] <= qp.q[:, 5].min() and qp.q[:, 5].max() <= Q6_RANGE[1]
    assert qp.summary()["joint_limits"]["position_violations"]["panda_joint6"] == 0.0
    # ... and holds its speed to the limit up to what the one-sample estimates of the task and base accelerations
    # miss (the plant's acceleration is not the one the QP bounded): 1e-3 of it
    assert np.abs(qp.dq[:, 5]).max() <= DQ6_MAX * (1 + 1e-3)
    # with the tip on its path all along (the null space of a 7-joint arm on a 3-D task does the avoiding)
    assert qp.summary()["max_path_error_m"] < 1e-6


def test_torque_urdf_saturates_at_the_effort(narrowed):
    s = load_scenario(narrowed).replace(displacement=np.array([0.3, 0.0, 0.0]), duration=0.25)
    effort = _urdf_limits(example_robot_data_urdf("panda"), [f"panda_joint{j}" for j in range(1, 8)])[:, 3]
    free = simulate(s.replace(limits={"torque": "none"}))
    capped = simulate(s)
    over = np.abs(free.tau).max(axis=0) > effort
    assert over[1]  # the fast line needs more than joint 2's 87 N m without the limit
    assert np.all(np.abs(capped.tau) <= effort * (1 + 1e-12))
    assert np.any(np.isclose(np.abs(capped.tau).max(axis=0)[over], effort[over]))


def test_on_violation_stop_ends_with_status_limit_exit_3_and_writes_the_files(narrowed, tmp_path, capsys):
    text = narrowed.read_text() + '\n[limits]\non_violation = "stop"\n'
    path = narrowed.parent / "stop.toml"
    path.write_text(text)
    out = tmp_path / "run"
    assert cli.main(["run", str(path), "--out", str(out), "--no-plots"]) == 3
    assert "stopped" in capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "limit"
    log = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    q6 = log["q_6"]
    # it stopped at the first sample outside: every sample before it was inside joint 6's range and speed limit
    assert q6[-1] > Q6_RANGE[1] or abs(log["dq_6"][-1]) > DQ6_MAX
    assert np.all((q6[:-1] <= Q6_RANGE[1]) & (np.abs(log["dq_6"][:-1]) <= DQ6_MAX))
    assert summary["settings"]["limits"]["on_violation"] == "stop"


def test_respects_limits_in_list_json_is_the_declaration(capsys):
    assert cli.main(["list", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)["controllers"]
    for entry in listed:
        assert entry["respects_limits"] is get_controller(entry["name"]).respects_limits
    flags = {c["name"]: c["respects_limits"] for c in listed}
    assert flags["qp-vs"] is True and flags["pinv"] is False
