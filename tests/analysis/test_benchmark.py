"""flexbase benchmark: the table against the runs' own summaries, ratios to pinv, resume, one-line errors.

A short scenario (paper-3r, T = 1 s, 1 s settle) keeps it fast: 3 methods,
1 robustness draw, the recommended controller also on MuJoCo.
"""

import json

import numpy as np
import pytest

from flexbase.analysis import benchmark as bm
from flexbase.cli import main
from flexbase.loop.scenario import load_scenario
from flexbase.loop.simulate import simulate

SHORT = """# short paper-3r line
robot = "paper-3r"
controller = "pinv"
settle = 1.0
[initial]
q = [0.0, 0.5, 0.5]
[path]
type = "line"
displacement = [-0.3, 0.0]
duration = 1.0
[gains]
g_b = 30.0
"""


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    root = tmp_path_factory.mktemp("bench")
    path = root / "short.toml"
    path.write_text(SHORT)
    methods = ["pinv", "pinv-vs", bm.recommended()]
    result = bm.benchmark([str(path)], methods, root / "out", workers=1, progress=False, draws=1)
    return root, path, methods, result


def test_rows_are_the_runs_summaries_and_ratios_to_pinv(run):
    root, path, methods, result = run
    rows = {(r["method"], r["plant"]): r for r in result["rows"]}
    assert set(rows) == {(m, "pinocchio") for m in methods} | {(bm.recommended(), "mujoco")}
    for (method, plant), row in rows.items():
        result_ = simulate(load_scenario(str(path)).replace(controller=method, plant=plant))
        s = result_.summary()
        assert row["completed"] == s["completed"]
        assert row["peak_vibration_m"] == pytest.approx(s["peak_base_vibration_m"], rel=1e-12)
        assert row["residual_vibration_m"] == pytest.approx(s["residual_base_vibration_m"], rel=1e-12)
        assert row["max_tip_error_m"] == pytest.approx(s["max_tip_error_m"], rel=1e-12)
        assert row["peak_torque_Nm"] == pytest.approx(np.abs(result_.tau).max(), rel=1e-12)
        # energy: the trapezoid rule of |tau . dq| agrees with the rectangle sum to the step's order
        power = np.abs(np.sum(result_.tau * result_.dq, axis=1))
        assert row["energy_J"] == pytest.approx(np.trapezoid(power, result_.t), rel=1e-2)
        pinv = rows["pinv", "pinocchio"]
        assert row["residual_vibration_ratio"] == pytest.approx(
            row["residual_vibration_m"] / pinv["residual_vibration_m"]
        )
    assert rows["pinv", "pinocchio"]["peak_vibration_ratio"] == 1.0


def test_vibration_energy_is_the_spring_and_the_base_kinetic_energy_summed(run):
    """paper-3r's base translates with the whole robot (5 + 1 + 1 + 0.5 kg) on a spring of K_b: sum of
    1/2 K_b xi^2 + 1/2 m v_b^2 over the samples, times dt."""
    root, path, methods, result = run
    rows = {(r["method"], r["plant"]): r for r in result["rows"]}
    scenario = load_scenario(str(path))
    r = simulate(scenario.replace(controller="pinv-vs"))
    E = 0.5 * scenario.robot.K_b[0, 0] * r.xi[:, 0] ** 2 + 0.5 * 7.5 * r.vb[:, 0] ** 2
    assert rows["pinv-vs", "pinocchio"]["vibration_energy_Js"] == pytest.approx(np.sum(E) * scenario.dt, rel=1e-9)


def test_ratios_to_the_optimum_beside_those_to_pinv():
    """Each metric of bm.RATIOS over pinv's and over optimal's of the same scenario (the MuJoCo row's over the
    pinocchio plant's); none to an optimum that did not complete."""
    def summary(peak, residual, energy, completed=True):
        return {"summary": {"completed": completed, "peak_vibration_m": peak, "residual_vibration_m": residual,
                            "vibration_energy_Js": energy}, "error": None}

    cases, records = {}, {}
    for label, opt_done in (("a", True), ("b", False)):
        for method, plant, values in (("pinv", "pinocchio", (4.0, 2.0, 8.0)), ("optimal", "pinocchio", (1.0, 0.5, 2.0)),
                                      ("x", "pinocchio", (2.0, 1.0, 3.0)), ("x", "mujoco", (3.0, 1.5, 4.0))):
            key = f"{label}-{method}-{plant}"
            cases[key] = {"label": label, "plant": plant, "method": method, "draw": None}
            records[key] = summary(*values, completed=opt_done or method != "optimal")
    rows = {(r["scenario"], r["method"], r["plant"]): r for r in bm.table(cases, records, ["pinv", "optimal", "x"])}
    x, mj = rows["a", "x", "pinocchio"], rows["a", "x", "mujoco"]
    assert (x["peak_vibration_to_optimum"], x["residual_vibration_to_optimum"], x["vibration_energy_to_optimum"]) \
        == (2.0, 2.0, 1.5)
    assert (x["peak_vibration_ratio"], x["vibration_energy_ratio"]) == (0.5, 3.0 / 8.0)
    assert (mj["peak_vibration_to_optimum"], mj["vibration_energy_to_optimum"]) == (3.0, 2.0)
    assert rows["b", "x", "pinocchio"]["peak_vibration_to_optimum"] is None
    assert rows["b", "x", "pinocchio"]["peak_vibration_ratio"] == 0.5


def test_optimal_is_among_the_default_methods():
    """The benchmark's ceiling is compared by default."""
    assert bm.OPTIMUM in bm.resolve_inputs(["paper-fast"], None)[1]


def test_settling_time_is_the_last_time_above_5_percent_of_the_peak(run):
    root, path, methods, result = run
    r = simulate(load_scenario(str(path)).replace(controller="pinv"))
    defl = np.abs(r.xi[:, 0])
    row = next(x for x in result["rows"] if x["method"] == "pinv")
    t = row["settling_time_s"]
    if t is None:
        assert defl[-1] > 0.05 * defl.max()
    else:
        assert np.all(defl[r.t >= t] <= 0.05 * defl.max())
        assert defl[r.t < t].size and defl[r.t < t][-1] > 0.05 * defl.max()


def test_markdown_table_shows_the_rows_and_the_targets(run):
    root, path, methods, result = run
    text = (root / "out" / "benchmark.md").read_text()
    sections = {part.splitlines()[0]: part for part in text.split("\n## ")[1:]}
    for row in result["rows"]:
        line = next(
            x for x in sections[f"short, {row['plant']} plant"].splitlines() if x.startswith(f"| {row['method']} |")
        )
        assert f"{1e3 * row['residual_vibration_m']:.3g}" in line
        assert f"{1e3 * row['peak_vibration_m']:.3g}" in line
    assert f"The recommended controller, `{bm.recommended()}`" in sections
    assert (root / "out" / "benchmark.png").stat().st_size > 0
    stored = json.loads((root / "out" / "benchmark.json").read_text())
    assert stored["rows"] == json.loads(json.dumps(result["rows"]))


def test_robustness_column_is_the_median_of_the_draws(run):
    root, path, methods, result = run
    for row in result["rows"]:
        if row["plant"] != "pinocchio":
            continue
        case = json.loads((root / "out" / "cases" / f"short--{row['method']}--draw0.json").read_text())
        assert row["robust_median_residual_m"] == case["summary"]["residual_vibration_m"]


def test_resume_runs_nothing_again(run):
    root, path, methods, result = run
    again = bm.benchmark([str(path)], methods, root / "out", workers=1, progress=False, plots=False, draws=1)
    assert again["skipped_already_stored"] == again["cases"] == result["cases"]
    assert again["rows"] == result["rows"]


def test_unknown_method_and_scenario_are_one_line_errors(capsys, tmp_path):
    assert main(["benchmark", "paper-fast", "--methods", "nope", "--out", str(tmp_path)]) == 2  # argparse's choice
    assert main(["benchmark", "no-such-scenario", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err and all(line.startswith("flexbase") for line in err)


def test_progress_and_summary_count_the_same_failures(capsys, tmp_path):
    """One definition (bm.failed: the case raised): a case whose path leaves the reach fails, one stopped by its joint
    speed bound ran and did not complete, one completes; the progress line and the summary agree."""
    names = []
    for name, text in (("ok", SHORT), ("bounded", SHORT + "[simulation]\nmax_joint_speed = 1e-3\n"),
                       ("far", SHORT.replace("displacement = [-0.3, 0.0]", "displacement = [-3.0, 0.0]"))):
        (tmp_path / f"{name}.toml").write_text(text)
        names.append(str(tmp_path / f"{name}.toml"))
    out = tmp_path / "out"
    assert main(["benchmark", *names, "--methods", "pinv", "--draws", "0", "--workers", "1", "--no-plots",
                 "--out", str(out)]) == 0
    captured = capsys.readouterr()
    records = [json.loads(p.read_text()) for p in (out / "cases").glob("*.json")]
    per = len(records) // 3  # cases per scenario (pinv and the methods always compared)
    assert len(records) == 3 * per and per >= 1
    errors = [r for r in records if r["case_id"].startswith("far--")]
    assert all(bm.failed(r) and "path.displacement" in r["error"] for r in errors) and len(errors) == per
    assert not any(bm.failed(r) for r in records if r not in errors)
    bounded = [r for r in records if r["case_id"].startswith("bounded--")]
    assert all(r["summary"]["completed"] is False for r in bounded) and len(bounded) == per
    progress = captured.err.strip().splitlines()[-1]
    assert progress.startswith(f"benchmark: {3 * per}/{3 * per} done, {per} failed,")
    assert f"{3 * per} cases (0 already stored): {per} failed (an error, no result), {per} ran and did not " \
           "complete" in captured.out
