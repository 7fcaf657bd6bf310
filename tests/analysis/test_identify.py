"""flexbase identify: the mount's K_b and D_b from simulated, noisy logs.

The logs are closed-loop runs of the simulator (the plant integrates eq. (1) with the true K_b, D_b) with
seeded Gaussian measurement noise of a stated standard deviation on every measured column (:data:`NOISE`).
The truth is the robot the plant ran; the claims are the issue's: stiffness within 3 %, damping within 20 %,
the truth within 3 standard errors in every draw, and, over the draws, a spread of the estimates that the
reported standard errors neither under- nor overstate (ratio in 0.5 .. 1.6).
"""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT
from scipy.integrate import solve_ivp

from flexbase.analysis.identify import free_decay, identify, log_from_columns
from flexbase.cli import main
from flexbase.loop.scenario import load_scenario
from flexbase.loop.simulate import simulate
from flexbase.robots.model import planar_4r_xy
from flexbase.robots.schema import load_robot

#: Standard deviation of the measurement noise per column prefix (SI: m or rad, m/s, rad, rad/s, N m).
NOISE = {"xi": 1e-5, "vb": 1e-4, "q": 1e-5, "dq": 1e-3, "tau": 1e-2}
FLEX7 = ROOT / "src" / "flexbase" / "data" / "robots" / "flex7.toml"


def noisy_log(result, seed, with_vb=False):
    """The measured columns of a run (t, xi, q, dq, tau; vb if asked) with seeded noise of :data:`NOISE`."""
    rng = np.random.default_rng(seed)
    cols = {"t": result.t}
    for name, values in result.columns().items():
        prefix = name.split("_")[0]
        if prefix in ("xi", "q", "dq", "tau") or (with_vb and prefix == "vb"):
            cols[name] = values + rng.normal(0.0, NOISE[prefix], values.shape)
    return cols


def gravity_flex7(folder: Path) -> Path:
    """flex7 with gravity on (its tilt axes then carry the arm's weight)."""
    text = FLEX7.read_text().replace(
        'urdf = "flex7.urdf"', f'urdf = "{FLEX7.with_suffix(".urdf")}"\ngravity = [0.0, 0.0, -9.81]'
    )
    path = folder / "flex7-gravity.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Identification experiments: the base released from a deflection while the arm moves (pinv: no damping by the
    arm)."""
    coupled = replace(planar_4r_xy(), K_b=[[500.0, 150.0], [150.0, 800.0]], D_b=[[1.0, 0.2], [0.2, 1.5]])
    g7 = load_robot(str(gravity_flex7(tmp_path_factory.mktemp("g7"))))
    specs = {
        "paper-3r": load_scenario("paper-fast").replace(controller="pinv", xi0=[0.01]),
        "planar-4r-xy-coupled": load_scenario("planar-4r-xy").replace(
            robot=coupled, controller="pinv", xi0=[0.01, -0.01], duration=3.0, settle=3.0
        ),
        "flex7-gravity": load_scenario("flex7-line").replace(
            robot=g7, controller="pinv", xi0=[0.005, -0.005, 0.005, -0.005], settle=2.0
        ),
    }
    out = {}
    for name, scenario in specs.items():
        result = simulate(scenario)
        assert result.completed, result.message
        out[name] = (scenario.robot, result)
    return out


@pytest.mark.parametrize("name, draws, with_vb", [("paper-3r", 12, False), ("planar-4r-xy-coupled", 12, True),
                                                  ("flex7-gravity", 3, False)])
def test_identify_recovers_the_mount_with_honest_errors(runs, name, draws, with_vb):
    robot, result = runs[name]
    K0, D0 = robot.K_b, robot.D_b
    estimates = []
    for seed in range(draws):
        r = identify(log_from_columns(noisy_log(result, seed, with_vb), robot), robot)
        for est, std, truth, tol in ((r.stiffness, r.stiffness_std, K0, 0.03), (r.damping, r.damping_std, D0, 0.20)):
            scale = np.sqrt(np.outer(np.diag(truth), np.diag(truth)))  # off-diagonals relative to their rows' diagonals
            assert np.all(np.abs(est - truth) <= tol * scale), (name, seed, est, truth)
            assert np.all(np.abs(est - truth) < 3 * std), (name, seed, (est - truth) / std)
        for c, sigma in r.noise_std.items():  # the noise the errors propagate is the noise there is
            assert sigma == pytest.approx(NOISE[c.split("_")[0]], rel=0.1), c
        estimates.append((r.stiffness, r.damping, r.stiffness_std, r.damping_std))
    if draws >= 10:
        K, D, K_std, D_std = (np.array(a) for a in zip(*estimates))
        for est, std in ((K, K_std), (D, D_std)):
            ratio = est.std(axis=0, ddof=1) / std.mean(axis=0)
            assert np.all((ratio > 0.5) & (ratio < 1.6)), ratio


def test_diagonal_fit_and_cli_json_and_out(runs, tmp_path):
    _, result = runs["paper-3r"]
    log = tmp_path / "log.csv"
    cols = noisy_log(result, 0)
    np.savetxt(
        log, np.column_stack(list(cols.values())), delimiter=",", header=",".join(cols), comments="", fmt="%.17g"
    )
    out = tmp_path / "identified.toml"
    assert main(["identify", str(log), "--robot", "paper-3r", "--json", "--diagonal", "--out", str(out)]) == 0
    identified = load_robot(str(out))
    assert identified.K_b[0, 0] == pytest.approx(500.0, rel=0.03) and identified.D_b[0, 0] == pytest.approx(
        1.0, rel=0.2
    )
    assert identified.planar is not None and identified.n == 3  # the preset's arm, with the identified mount


def test_json_keys_exact(runs, tmp_path, capsys):
    _, result = runs["planar-4r-xy-coupled"]
    cols = noisy_log(result, 1)
    log = tmp_path / "log.csv"
    np.savetxt(
        log, np.column_stack(list(cols.values())), delimiter=",", header=",".join(cols), comments="", fmt="%.17g"
    )
    capsys.readouterr()
    robot_file = tmp_path / "coupled.toml"  # the plant's coupled mount, as a robot file (the values are not used)
    robot_file.write_text('preset = "planar-4r-xy"\n[[base]]\nstiffness = [500.0, 150.0]\ndamping = [1.0, 0.2]\n'
                          '[[base]]\nstiffness = [150.0, 800.0]\ndamping = [0.2, 1.5]\n')
    assert main(["identify", str(log), "--robot", str(robot_file), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data) == {"stiffness", "damping", "stiffness_std", "damping_std", "residual_rms", "condition_number"}
    assert np.array(data["stiffness"]).shape == (2, 2) and np.allclose(data["stiffness"], np.array(data["stiffness"]).T)
    assert np.allclose(data["stiffness"], [[500.0, 150.0], [150.0, 800.0]], rtol=0.03, atol=0.03 * 500)


def _write(path, cols):
    np.savetxt(
        path, np.column_stack(list(cols.values())), delimiter=",", header=",".join(cols), comments="", fmt="%.17g"
    )


def still_log(robot, seed=0, rows=4000):
    """The arm held still at rest and the base at rest: only measurement noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(rows) * 1e-3
    cols = {"t": t, **{f"xi_{i + 1}": rng.normal(0, NOISE["xi"], rows) for i in range(robot.k)}}
    cols.update({f"q_{j + 1}": 0.5 + rng.normal(0, NOISE["q"], rows) for j in range(robot.n)})
    cols.update({f"dq_{j + 1}": rng.normal(0, NOISE["dq"], rows) for j in range(robot.n)})
    return cols


@pytest.mark.parametrize("preset", ["paper-3r", "planar-4r-xy"])
def test_no_excitation_refused(preset, tmp_path, capsys):
    robot = load_robot(preset)
    log, out = tmp_path / "still.csv", tmp_path / "id.toml"
    _write(log, still_log(robot))
    assert main(["identify", str(log), "--robot", preset, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert (
        "not enough excitation" in err
        and "condition number" in err
        and "stiffness[" in err
        and len(err.splitlines()) == 1
    )
    assert not out.exists()


def test_one_direction_excited_names_the_other(tmp_path, capsys):
    """planar-4r-xy moved in x only: the y stiffness is named as what the log cannot give, and the model's kept."""
    robot = load_robot("planar-4r-xy")
    cols = still_log(robot)
    cols["xi_1"] = cols["xi_1"] + 0.01 * np.cos(8.0 * cols["t"])
    log = tmp_path / "x-only.csv"
    _write(log, cols)
    capsys.readouterr()
    assert main(["identify", str(log), "--robot", "planar-4r-xy", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert any("stiffness[2][2]" in c for c in data["not_determined"])
    # the model's value kept (up to what its direction shares with the determined ones; noise alone: thousands off)
    assert data["stiffness"][1][1] == pytest.approx(robot.K_b[1, 1], rel=1e-3)


def _bad(cols, tmp_path, capsys, robot="paper-3r"):
    log, out = tmp_path / "bad.csv", tmp_path / "id.toml"
    _write(log, cols)
    code = main(["identify", str(log), "--robot", robot, "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "Traceback" not in err and not out.exists()
    return err


def test_bad_logs_are_one_line_errors(tmp_path, capsys):
    robot = load_robot("paper-3r")
    good = still_log(robot)
    assert "unknown column 'foo'" in _bad({**good, "foo": good["t"]}, tmp_path, capsys)
    assert "dq_*" in _bad({c: v for c, v in good.items() if c != "dq_2"}, tmp_path, capsys)
    assert "'t' is missing" in _bad({c: v for c, v in good.items() if c != "t"}, tmp_path, capsys)
    t = good["t"].copy()
    t[100] = t[98]
    assert "t: must increase" in _bad({**good, "t": t}, tmp_path, capsys)
    xi = good["xi_1"].copy()
    xi[7] = np.nan
    assert "data row 8" in _bad({**good, "xi_1": xi}, tmp_path, capsys)
    assert "k = 2" in _bad(good, tmp_path, capsys, robot="planar-4r-xy")  # a k = 1 log for a k = 2 robot
    assert "LOG: file not found" in _bad_path(tmp_path / "missing.csv", capsys)


def _bad_path(path, capsys):
    assert main(["identify", str(path), "--robot", "paper-3r"]) == 2
    return capsys.readouterr().err


@pytest.mark.parametrize("preset, xi0", [("paper-3r", [0.01]), ("planar-4r-xy", [0.01, -0.005])])
def test_free_decay_frequency_and_damping_ratio(preset, xi0):
    """Arm held still, base released: f and zeta against the analytic ones of the total mass on the mount.

    The log integrates the base rows with the arm locked (H_b = total mass for planar translations) and carries
    the noise of :data:`NOISE`; the reference is sqrt(K/m) / (2 pi) and D / (2 sqrt(K m)) with m the sum of the
    preset's masses.
    """
    robot = load_robot(preset)
    k = robot.k
    m = robot.planar.base_mass + robot.planar.link_masses.sum()
    t = np.arange(0.0, 10.0, 1e-3)
    sol = solve_ivp(lambda _, x: np.r_[x[k:], -(robot.K_b @ x[:k] + robot.D_b @ x[k:]) / m], (0.0, t[-1]),
                    np.r_[xi0, np.zeros(k)], t_eval=t, rtol=1e-11, atol=1e-14)
    f_ref = np.sqrt(np.diag(robot.K_b) / m) / (2 * np.pi)
    zeta_ref = np.diag(robot.D_b) / (2 * np.sqrt(np.diag(robot.K_b) * m))
    for seed in range(3):
        cols = still_log(robot, seed, t.size)
        for i in range(k):
            cols[f"xi_{i + 1}"] = cols[f"xi_{i + 1}"] + sol.y[i]
        r = free_decay(log_from_columns(cols, robot), robot)
        assert np.all(np.abs(r.frequency_hz - f_ref) < 3 * r.frequency_hz_std)
        assert np.all(np.abs(r.damping_ratio - zeta_ref) < 3 * r.damping_ratio_std)
        assert np.allclose(np.diag(r.stiffness), np.diag(robot.K_b), rtol=0.03)
        assert np.allclose(np.diag(r.damping), np.diag(robot.D_b), rtol=0.2)


def test_free_decay_refuses_a_moving_arm(runs, tmp_path, capsys):
    _, result = runs["paper-3r"]
    log = tmp_path / "moving.csv"
    _write(log, noisy_log(result, 0))
    assert main(["identify", str(log), "--robot", "paper-3r", "--free-decay"]) == 2
    assert "held still" in capsys.readouterr().err


def test_identified_urdf_robot_file_round_trips(runs, tmp_path):
    """The written robot TOML of a URDF robot loads, keeps its URDF and carries the identified K_b, D_b."""
    robot, result = runs["flex7-gravity"]
    r = identify(log_from_columns(noisy_log(result, 5), robot), robot)
    from flexbase.analysis.identify import write_identified

    sub = tmp_path / "elsewhere"
    sub.mkdir()
    path = write_identified(robot, r, sub / "flex7-identified.toml")
    again = load_robot(str(path))
    assert np.allclose(again.K_b, r.stiffness) and np.allclose(again.D_b, r.damping)
    assert again.urdf == robot.urdf and np.allclose(again.gravity, robot.gravity) and again.n == robot.n


@pytest.fixture(scope="module")
def panda_fast():
    """panda-mount (gravity on) released from a deflection while the arm runs its line fast (0.6 s): the arm's
    accelerations, the one known mass, show the platform's."""
    scenario = load_scenario("panda-mount-line").replace(
        controller="pinv", duration=0.6, settle=2.0, xi0=[0.002, -0.002, -0.03, -0.002]
    )
    result = simulate(scenario)
    assert result.completed, result.message
    return scenario.robot, result


def test_platform_mass_and_inertia_recovered(panda_fast, tmp_path, capsys):
    """The model's platform 30 % light and its inertia 30 % small: --platform recovers the plant's 12 kg and
    I_yy = 0.3 kg m^2 (the tilt axis ry) within 1 % / 3 % and 3 standard errors; the others are not seen."""
    robot, result = panda_fast
    mount = robot.mount
    wrong = replace(robot, mount=replace(mount, mass=0.7 * mount.mass, inertia=0.7 * mount.inertia))
    for seed in range(3):
        r = identify(log_from_columns(noisy_log(result, seed), robot), wrong, platform=True).platform
        assert abs(r["platform_mass"] - mount.mass) < min(0.01 * mount.mass, 3 * r["platform_mass_std"]), (seed, r)
        I_yy, I_yy_std = r["platform_inertia"][1][1], r["platform_inertia_std"][1][1]
        assert abs(I_yy - mount.inertia[1, 1]) < min(0.03 * mount.inertia[1, 1], 3 * I_yy_std), (seed, I_yy, I_yy_std)
        assert r["platform_not_seen"] == ["platform_inertia[1][1]", "platform_inertia[1][2]",
                                          "platform_inertia[1][3]",
                                          "platform_inertia[2][3]", "platform_inertia[3][3]"]
    # the CLI: --json keys and the written robot TOML carries the identified platform
    log, model_file, out = tmp_path / "log.csv", tmp_path / "light.toml", tmp_path / "identified.toml"
    _write(log, noisy_log(result, 0))
    shipped = ROOT / "src" / "flexbase" / "data" / "robots" / "panda-mount.toml"
    model_file.write_text(shipped.read_text().replace("mass = 12.0", "mass = 8.4"))
    capsys.readouterr()
    assert main(["identify", str(log), "--robot", str(model_file), "--platform", "--json", "--out", str(out)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert {"platform_mass", "platform_mass_std", "platform_inertia", "platform_inertia_std",
            "platform_not_seen"} <= set(data)
    again = load_robot(str(out))
    assert again.mount.mass == pytest.approx(data["platform_mass"]) and abs(again.mount.mass - 12.0) < 0.12
    assert again.mount.inertia[1, 1] == pytest.approx(data["platform_inertia"][1][1])
    assert again.mount.inertia[0, 0] == mount.inertia[0, 0]  # not seen: the model's value kept


def test_platform_unseen_combination_named(tmp_path, capsys):
    """xarm7-mount (x, y, rx, ry): the platform's I_zz enters the base rows only through products of the tilt
    rates, which this log does not excite: named as not determined (the model's value kept), the rest reported;
    --platform needs a [mount]."""
    scenario = load_scenario("xarm7-mount-line").replace(controller="pinv", settle=1.0,
                                                         xi0=[0.005, -0.005, 0.005, -0.005])
    result = simulate(scenario)
    log = tmp_path / "xarm.csv"
    _write(log, noisy_log(result, 0))
    capsys.readouterr()
    assert main(["identify", str(log), "--robot", "xarm7-mount", "--platform", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert "1.00 platform_inertia[3][3]" in data["not_determined"]
    assert data["platform_inertia"][2][2] == pytest.approx(scenario.robot.mount.inertia[2, 2], rel=1e-3)
    assert main(["identify", str(log), "--robot", "xarm7-mount", "--platform"]) == 0
    assert "not determined by this log (the model's values kept along it): 1.00 platform_inertia[3][3]" in (
        capsys.readouterr().out)
    _write(log, still_log(load_robot("paper-3r")))
    assert main(["identify", str(log), "--robot", "paper-3r", "--platform"]) == 2
    assert "--platform" in capsys.readouterr().err


#: Draws per case of the honest-error test: at least 90 % of them (9 of 10) must hold the truth within 3 std.
DRAWS = 10


@pytest.fixture(scope="module")
def released_runs():
    """Short identification runs (2.5 s), each released from a seeded random deflection: ``case -> [(robot, result)]``.

    paper-3r (k = 1), the coupled planar 4R mount (full 2 x 2 K_b, D_b) and the diagonal planar 4R mount (fitted
    with ``diagonal``), all with ``pinv`` (no damping of the base by the arm).
    """
    coupled = replace(planar_4r_xy(), K_b=[[500.0, 150.0], [150.0, 800.0]], D_b=[[1.0, 0.2], [0.2, 1.5]])
    bases = {"paper-3r": load_scenario("paper-fast").replace(controller="pinv", duration=2.0, settle=0.5),
             "coupled": load_scenario("planar-4r-xy").replace(robot=coupled, controller="pinv", duration=2.0,
                                                              settle=0.5),
             "diagonal": load_scenario("planar-4r-xy").replace(controller="pinv", duration=2.0, settle=0.5)}
    out = {}
    for case, base in bases.items():
        rng = np.random.default_rng(7)
        out[case] = []
        for _ in range(DRAWS):
            scenario = base.replace(xi0=list(rng.uniform(0.004, 0.012, base.robot.k) * rng.choice([-1, 1],
                                                                                                  base.robot.k)))
            result = simulate(scenario)
            assert result.completed, result.message
            out[case].append((scenario.robot, result))
    return out


@pytest.mark.parametrize("case", ["paper-3r", "coupled", "diagonal"])
@pytest.mark.parametrize("noisy", [False, True], ids=["clean", "noisy"])
def test_the_truth_lies_within_3_std_in_90_percent_of_draws(released_runs, case, noisy):
    """Clean logs (no noise: the error is the derivative filter's) and noisy ones (:data:`NOISE`), full fits (paper-3r,
    the coupled mount) and a diagonal fit (the diagonal mount): in >= 90 % of the seeded draws every entry of K_b and
    D_b lies within 3 reported standard errors of the plant's.  The model given to identify is 20 % off (its values
    are used only along directions the log does not determine: none here)."""
    held = 0
    for seed, (robot, result) in enumerate(released_runs[case]):
        cols = noisy_log(result, seed) if noisy else {c: v for c, v in result.columns().items()
                                                      if c == "t" or c.split("_")[0] in ("xi", "q", "dq")}
        model = replace(robot, K_b=1.2 * robot.K_b, D_b=1.2 * robot.D_b)
        r = identify(log_from_columns(cols, model), model, diagonal=case == "diagonal")
        assert r.not_determined == [], (case, seed, r.not_determined)
        fitted = np.ones((robot.k, robot.k), bool) if case != "diagonal" else np.eye(robot.k, dtype=bool)
        ok = all(np.all(np.abs(est - truth)[fitted] < 3 * std[fitted]) for est, std, truth in
                 ((r.stiffness, r.stiffness_std, robot.K_b), (r.damping, r.damping_std, robot.D_b)))
        held += ok
    assert held >= 0.9 * DRAWS, (case, noisy, held)


def test_the_error_of_a_diagonal_model_is_in_its_standard_errors(released_runs):
    """A diagonal fit of the coupled mount (150 N/m off the diagonal): the diagonal model is wrong by far more than
    the noise (its stiffness taken alone is biased by tens of N/m, against ~0.05 N/m of noise error in the full fit);
    that error, from the full fit of the same log, is in the covariance, so the combination it spoils is named as not
    determined (before: reported as determined to +- 0.2 N/m, 140 std from the truth) and the truth lies within 3
    standard errors of what is reported."""
    for seed, (robot, result) in enumerate(released_runs["coupled"][:3]):
        r = identify(log_from_columns(noisy_log(result, seed), robot), robot, diagonal=True)
        assert r.not_determined, seed
        error = np.abs(np.diag(r.stiffness - robot.K_b))
        assert np.all(error < 3 * np.diag(r.stiffness_std)), (error, np.diag(r.stiffness_std))


@pytest.fixture(scope="module")
def ordinary_planar():
    """An ordinary run (planar-4r-xy with its pinv-vs, which damps the base: no release, little base motion)."""
    scenario = load_scenario("planar-4r-xy")
    result = simulate(scenario)
    assert result.completed, result.message
    return scenario.robot, result


def test_a_noisy_ordinary_run_reports_what_it_determines_and_names_the_rest(ordinary_planar, tmp_path, capsys):
    """The full fit of a noisy log of an ordinary run: the base barely moves, so D_b (1 N s/m, a damping ratio of
    0.1 %) is not determined; K_b is reported within 3 % and 3 std of the truth, the damping directions are named
    and keep the model's values (here 2 N s/m, the model given), and the exit status is 0."""
    robot, result = ordinary_planar
    log, model = tmp_path / "ordinary.csv", tmp_path / "model.toml"
    _write(log, noisy_log(result, 0))
    model.write_text('preset = "planar-4r-xy"\n[[base]]\nstiffness = [500.0, 0.0]\ndamping = [2.0, 0.0]\n'
                     '[[base]]\nstiffness = [0.0, 800.0]\ndamping = [0.0, 2.0]\n')
    capsys.readouterr()
    assert main(["identify", str(log), "--robot", str(model), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    K, K_std = np.array(data["stiffness"]), np.array(data["stiffness_std"])
    assert np.all(np.abs(K - robot.K_b) < 3 * K_std) and np.allclose(K, robot.K_b, rtol=0.03, atol=0.03 * 500)
    named = " ".join(data["not_determined"])
    assert "damping[1][1]" in named and "damping[2][2]" in named and "stiffness" not in named
    assert np.allclose(data["damping"], [[2.0, 0.0], [0.0, 2.0]], atol=0.05)
    assert main(["identify", str(log), "--robot", str(model)]) == 0
    assert "not determined by this log (the model's values kept along it): " in capsys.readouterr().out


def test_a_full_disk_leaves_no_partial_file(runs, tmp_path, capsys, monkeypatch):
    """--out on a full disk (the write fails with ENOSPC after the file was created): one line naming --out, exit 2,
    and no file left beside the log (written through results.io.atomic)."""
    import errno

    _, result = runs["paper-3r"]
    log = tmp_path / "log.csv"
    _write(log, noisy_log(result, 0))

    def full(self, text, *args, **kwargs):
        self.touch()
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Path, "write_text", full)
    capsys.readouterr()
    assert main(["identify", str(log), "--robot", "paper-3r", "--out", str(tmp_path / "ident.toml")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--out: cannot write" in err and "No space left on device" in err
    assert [p.name for p in tmp_path.iterdir()] == ["log.csv"]
