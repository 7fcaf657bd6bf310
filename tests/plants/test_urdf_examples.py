"""The shipped k > 1 examples (planar-4r-xy, flex7-line): pinv-vs tracks on both plants, and the plants agree."""

import numpy as np
import pytest

from flexbase.loop.log import log_columns
from flexbase.loop.metrics import translational
from flexbase.loop.scenario import load_scenario
from flexbase.loop.simulate import simulate
from flexbase.results.io import write_run

EXAMPLES = ["planar-4r-xy", "flex7-line"]


@pytest.fixture(scope="module", params=EXAMPLES)
def runs(request):
    scenario = load_scenario(request.param)
    return scenario, {plant: simulate(scenario.replace(plant=plant)) for plant in ("pinocchio", "mujoco")}


def test_example_tracks_under_a_millimetre_on_both_plants(runs):
    scenario, results = runs
    assert scenario.controller == "pinv-vs" and scenario.robot.k > 1
    for result in results.values():
        assert result.completed, result.message
        assert result.tip_err.max() < 1e-3


def test_plants_agree_on_peak_base_deflection(runs):
    _, results = runs
    peaks = {plant: r.summary()["peak_base_deflection_m"] for plant, r in results.items()}
    assert peaks["mujoco"] == pytest.approx(peaks["pinocchio"], rel=0.01)


def test_example_meets_an_algorithmic_singularity(runs):
    """Both paths were chosen to cross det J_vs = 0 under the paper's rule (the thresholds these files had, 1e4 and,
    for flex7's 7x7 J_vs of order 1e-5, 1e6): vibration suppression is switched off there and back on."""
    scenario, _ = runs
    threshold = {"planar-4r-xy": 1e4, "flex7-line": 1e6}[scenario.name]
    summary = simulate(scenario.replace(b_b_threshold=threshold, vs_cutoff=0.0)).summary()
    assert len(summary["singularity_crossings_s"]) >= 1
    off = summary["vs_off_intervals_s"]
    assert off and all(b - a < 0.5 for a, b in off)


def test_deflection_metric_counts_only_translations(runs):
    scenario, results = runs
    result = results["pinocchio"]
    prismatic = result.info.prismatic
    expected = {"planar-4r-xy": [True, True], "flex7-line": [True, True, False, False]}[scenario.name]
    np.testing.assert_array_equal(prismatic, expected)
    np.testing.assert_allclose(translational(result), np.linalg.norm(result.xi[:, :2], axis=1))


def test_csv_header_has_the_spec_columns_first_and_in_order(runs, tmp_path):
    """SPEC section 5: its columns first and in its order; a 3-D task adds tip_z / tip_des_z after tip_y / tip_des_y and
    its arm CoM's z and z acceleration only after arm_com_ay."""
    scenario, results = runs
    write_run(results["pinocchio"], tmp_path, plots=False)
    header = (tmp_path / "timeseries.csv").read_text().splitlines()[0].split(",")
    k, n = scenario.robot.k, scenario.robot.n
    axes = "xyz" if scenario.robot.m == 3 else "xy"
    spec = (["t"] + [f"{c}_{j}" for c, count in (("xi", k), ("vb", k), ("ab", k), ("q", n), ("dq", n), ("tau", n))
                     for j in range(1, count + 1)]
            + [f"tip_{a}" for a in axes] + [f"tip_des_{a}" for a in axes]
            + ["tip_err", "det_jvs", "b_b", "vs_active", "arm_com_x", "arm_com_y", "arm_com_ax", "arm_com_ay"])
    extras = ["arm_com_z", "arm_com_az"] if axes == "xyz" else []
    assert header[: len(spec) + len(extras)] == spec + extras
    assert header == [c for c, _, _ in log_columns(k, n, scenario.robot.m)]  # the rest: the other declared signals
