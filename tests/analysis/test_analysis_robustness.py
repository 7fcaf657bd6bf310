"""Robustness studies: reproducible from the seed, perturbations within their bounds, the nominal case equal to a plain
run."""

import numpy as np
import pytest

from flexbase.analysis.robustness import perturb, plan, robustness
from flexbase.cli import main
from flexbase.errors import FlexbaseError
from flexbase.loop.scenario import load_scenario
from flexbase.loop.simulate import simulate
from flexbase.robots.model import paper_3r
from flexbase.robots.schema import load_robot


def _short():
    """paper-slow's robot, start and gains on a 0.2 m path of 1 s, settle 0.5 s."""
    return load_scenario("paper-slow").replace(displacement=[-0.2, 0.0], duration=1.0, settle=0.5)


def test_same_seed_same_table_other_seed_other_draws(tmp_path):
    kwargs = dict(controllers=["pinv-vs", "pinv"], samples=3, model_error_pct=20.0, control_rates=[1000.0, 500.0],
                  base_acceleration="measured", accel_noise=0.05, velocity_noise=1e-4, torque_limit=20.0, workers=1,
                  progress=False)
    a = robustness(_short(), tmp_path / "a", seed=7, **kwargs)
    b = robustness(_short(), tmp_path / "b", seed=7, plots=False, **kwargs)
    assert (tmp_path / "a" / "table.csv").read_bytes() == (tmp_path / "b" / "table.csv").read_bytes()
    assert a.equals(b) and len(a) == 6 and (a.error == "").all()
    assert (tmp_path / "a" / "distributions.png").stat().st_size > 0
    factors = a.filter(regex="^f_").to_numpy()  # +-20 %, as given in percent
    assert factors.min() >= 0.8 and factors.max() <= 1.2 and np.ptp(factors) > 0.2
    args = (_short(), ["pinv"], 3, 20.0, [1000.0, 500.0], 0.0, 0.0, None, None)
    assert plan(*args[:3], 7, *args[3:])[1] == plan(*args[:3], 7, *args[3:])[1]
    assert plan(*args[:3], 7, *args[3:])[1] != plan(*args[:3], 8, *args[3:])[1]


def test_perturbation_scales_each_parameter_within_the_bound():
    robot = paper_3r()
    new, f = perturb(robot, 0.1, np.random.default_rng(0))
    assert all(0.9 <= v <= 1.1 for v in f.values()) and len(set(f.values())) == len(f)
    assert new.planar.base_mass == pytest.approx(robot.planar.base_mass * f["f_base_mass"])
    for j in range(3):
        assert new.planar.link_masses[j] == pytest.approx(robot.planar.link_masses[j] * f[f"f_mass_{j + 1}"])
        assert new.planar.link_inertia[j] == pytest.approx(robot.planar.link_inertia[j] * f[f"f_inertia_{j + 1}"])
    np.testing.assert_allclose(new.K_b, robot.K_b * f["f_K_b"])
    np.testing.assert_allclose(new.D_b, robot.D_b * f["f_D_b"])
    np.testing.assert_array_equal(new.planar.link_lengths, robot.planar.link_lengths)  # geometry is known exactly


def test_no_error_no_noise_is_the_nominal_run(tmp_path):
    scenario = _short()
    table = robustness(scenario, tmp_path, controllers=["pinv-vs"], samples=1, model_error_pct=0.0, workers=1,
                       progress=False, plots=False)
    nominal = simulate(scenario).summary()
    for key in ("peak_base_deflection_m", "residual_base_deflection_m", "max_tip_error_m", "max_joint_speed_rad_s"):
        assert table.loc[0, key] == pytest.approx(nominal[key], rel=1e-12)
    # sensor noise reaches the run: the same draw with a noisy measured base velocity tracks differently
    noisy = robustness(scenario, tmp_path / "noisy", controllers=["pinv-vs"], samples=1, model_error_pct=0.0,
                       velocity_noise=1e-3, workers=1, progress=False, plots=False)
    assert noisy.loc[0, "noise_seed"] == table.loc[0, "noise_seed"]
    assert noisy.loc[0, "max_tip_error_m"] != pytest.approx(table.loc[0, "max_tip_error_m"], rel=1e-6)


def test_lower_control_rates_keep_the_plant_at_1_ms():
    tasks, draws = plan(_short(), ["pinv"], 6, 0, 10.0, [1000.0, 250.0], 0.0, 0.0, None, None)
    for task in tasks.values():
        s = task["scenario"]
        assert s.dt / s.substeps <= 1e-3 + 1e-15
        assert s.control_rate == draws[task["sample"]]["control_rate"]
    assert {d["control_rate"] for d in draws.values()} == {1000.0, 250.0}


@pytest.mark.parametrize("argv, field", [
    (["--samples", "0"], "--samples"),
    (["--model-error", "150"], "--model-error"),
    (["--accel-noise", "0.1"], "--accel-noise"),
    (["--control-rates", "0"], "--control-rates"),
    (["--control-rates", "0.5"], "--control-rates"),
    (["--control-rates", "1000", "1.7"], "--control-rates"),  # no whole number of steps in T + settle
    (["--velocity-noise", "-1"], "--velocity-noise"),
    (["--accel-noise", "-1", "--base-acceleration", "measured"], "--accel-noise"),
    (["--torque-limit", "-5"], "--torque-limit"),
    (["--torque-limit", "nan"], "--torque-limit"),
    (["--samples", "10001"], "--samples"),
])
def test_bad_options_are_one_line_errors(tmp_path, capsys, argv, field):
    assert main(["robustness", "paper-slow", "--out", str(tmp_path / "r"), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"flexbase: error: {field}:") and "\n" not in err
    assert not (tmp_path / "r").exists()


def test_model_error_is_reported_in_percent_as_typed(tmp_path, capsys):
    assert main(["robustness", "paper-slow", "--out", str(tmp_path / "r"), "--model-error", "200"]) == 2
    assert (
        capsys.readouterr().err.strip() == "flexbase: error: --model-error: must be a percentage in [0, 100), got 200"
    )
    with pytest.raises(FlexbaseError, match=r"^--model-error: must be a single number"):
        plan(_short(), ["pinv"], 1, 0, [5.0, 10.0], None, 0.0, 0.0, None, None)


def test_identified_model_is_the_controllers_and_the_plant_stays_true(tmp_path):
    """--identified: the controller computes with the file's K_b (a wrong one tracks differently), the plant is the
    preset."""
    wrong = tmp_path / "wrong.toml"
    wrong.write_text('preset = "paper-3r"\n[[base]]\nstiffness = 350.0\ndamping = 1.0\n')
    tasks, _ = plan(_short(), ["pinv-vs"], 2, 0, 0.0, None, 0.0, 0.0, None, None, load_robot(str(wrong)))
    for task in tasks.values():
        assert task["controller_robot"].K_b[0, 0] == 350.0 and task["scenario"].robot.K_b[0, 0] == 500.0
    table = robustness(_short(), tmp_path / "r", controllers=["pinv-vs"], samples=1, model_error_pct=0.0, workers=1,
                       progress=False, plots=False, identified=load_robot(str(wrong)))
    assert table.loc[0, "peak_base_deflection_m"] != pytest.approx(
        simulate(_short()).summary()["peak_base_deflection_m"], rel=1e-6
    )
    assert main(["robustness", "paper-slow", "--out", str(tmp_path / "bad"), "--identified", "planar-4r-xy"]) == 2
    assert not (tmp_path / "bad").exists()


def test_a_study_where_every_case_errors_still_writes_its_table_and_summary(tmp_path):
    """Every run raises inside simulate (its path leaves the workspace): one row per case with its error, no metrics."""
    import json

    scenario = load_scenario("paper-fast").replace(displacement=[-2.0, 0.0])
    frame = robustness(scenario, tmp_path, samples=1, workers=1, progress=False, plots=True)
    assert len(frame) == 3 and frame.error.str.startswith("FlexbaseError: path.displacement").all()
    summary = json.loads((tmp_path / "summary.json").read_text())
    for c in ("pinv-vs", "pinv", "extended-jacobian"):
        assert summary["controllers"][c]["completed_share"] == 0.0 and summary["controllers"][c]["errors"] == 1
        assert summary["controllers"][c]["peak_base_deflection_m"] is None
    assert (tmp_path / "distributions.png").stat().st_size > 0
