"""Robustness studies: seeded Monte Carlo over what a real system gets wrong.

Each sample draws, from one :class:`numpy.random.Generator` seeded by
``seed``,

* a controller model off from the plant: every link mass and inertia, the
  base mass, K_b and D_b scaled by independent factors uniform in
  [1 - e, 1 + e], e = model_error_pct / 100 (the plant keeps the true robot; the
  controller computes with the perturbed one);
* a control rate from ``control_rates`` (the plant's RK4 step stays at or
  below 1 ms: substeps = ceil(1000 Hz / rate));
* the seed of the run's sensor noise (``velocity_noise`` on the measured
  base velocity, ``accel_noise`` on the measured base acceleration, which
  needs ``base_acceleration = "measured"``).

``identified`` (a robot, e.g. the robot TOML that ``flexbase identify --out``
wrote) replaces the plant's robot as the model the perturbation is drawn around:
the controllers then run with the identified K_b, D_b (times the drawn factors;
``model_error_pct = 0`` for exactly the identified model) against the true plant.

``torque_limit`` saturates the joint torques in every run.  Every
controller runs every sample (paired comparison).  The table has one row per
sample and controller: the draws and the SPEC section 5 metrics except
``wall_time_s`` and ``compile_time_s``, so the same seed gives the same table, byte for byte.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pandas as pd

from ..errors import FlexbaseError
from ..loop.scenario import MAX_SUBSTEPS, Scenario
from ..loop.simulate import simulate
from ..progress import Progress
from ..results.store import atomic, prepare_dir, write_json
from ..robots.model import Robot
from ..values import check_finite_positive, per_axis, scalar
from .execute import check_workers, run_tasks

CONTROLLERS = ("pinv-vs", "pinv", "extended-jacobian")
#: Metrics drawn in the figure and summarised in summary.json: (key, label, scale).
METRICS = (
    ("peak_base_deflection_m", "peak base deflection [mm]", 1e3),
    ("residual_base_deflection_m", "residual base deflection [mm]", 1e3),
    ("max_tip_error_m", "max tip error [mm]", 1e3),
    ("max_joint_speed_rad_s", "max joint speed [rad/s]", 1.0),
)
#: Plant step bound kept at lower control rates [Hz].
PLANT_RATE = 1000.0
#: Most Monte Carlo samples of one study (each runs every controller; the tasks are planned in memory).
MAX_SAMPLES = 10_000


def perturb(robot: Robot, fraction: float, rng: np.random.Generator) -> tuple[Robot, dict]:
    """A copy of a planar ``robot`` with masses, inertias, K_b and D_b scaled by factors in 1 +- ``fraction``.

    Returns
    -------
    Robot, dict
        The perturbed robot and the factors drawn, name -> value.
    """
    chain = robot.planar
    n = robot.n
    f = rng.uniform(1.0 - fraction, 1.0 + fraction, 2 * n + 3)
    factors = {"f_base_mass": f[0], **{f"f_mass_{j + 1}": f[1 + j] for j in range(n)},
               **{f"f_inertia_{j + 1}": f[1 + n + j] for j in range(n)}, "f_K_b": f[2 * n + 1], "f_D_b": f[2 * n + 2]}
    new_chain = replace(chain, base_mass=chain.base_mass * f[0], link_masses=chain.link_masses * f[1 : n + 1],
                        link_inertia=chain.link_inertia * f[n + 1 : 2 * n + 1])
    return replace(robot, planar=new_chain, K_b=robot.K_b * f[2 * n + 1], D_b=robot.D_b * f[2 * n + 2]), {
        k: float(v) for k, v in factors.items()
    }


def run_sample(task: dict) -> dict:
    """Simulate one sample with one controller; ``{"summary": ..., "error": ...}`` (error: None or one line)."""
    try:
        return {
            "summary": simulate(task["scenario"], controller_robot=task["controller_robot"]).summary(),
            "error": None,
        }
    except Exception as exc:  # recorded in the table; the study goes on
        return {"summary": None, "error": f"{type(exc).__name__}: {exc}".splitlines()[0]}


def plan(scenario: Scenario, controllers, samples: int, seed: int, model_error_pct: float, control_rates,
         accel_noise: float, velocity_noise: float, base_acceleration: str | None, torque_limit,
         identified: Robot | None = None) -> tuple[dict, dict]:
    """The tasks (key -> task) and each sample's draws (sample -> dict), all validated before anything runs."""
    if isinstance(samples, bool) or not isinstance(samples, int) or not 1 <= samples <= MAX_SAMPLES:
        raise FlexbaseError(f"--samples: must be a whole number from 1 to {MAX_SAMPLES}, got {samples!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise FlexbaseError(f"--seed: must be a whole number >= 0, got {seed!r}")
    model_error_pct = scalar("--model-error", model_error_pct)
    if not 0.0 <= model_error_pct < 100.0:
        raise FlexbaseError(f"--model-error: must be a percentage in [0, 100), got {model_error_pct:g}")
    if scenario.robot.planar is None:
        raise FlexbaseError(f"robot: the model perturbation needs a planar chain; {scenario.robot.name} is not one")
    model = scenario.robot if identified is None else identified
    if identified is not None and (identified.planar is None or (identified.k, identified.n, identified.task)
                                   != (scenario.robot.k, scenario.robot.n, scenario.robot.task)):
        raise FlexbaseError(f"--identified: {identified.name} must be a planar robot with the scenario robot's k = "
                            f"{scenario.robot.k}, n = {scenario.robot.n} and task {scenario.robot.task}")
    base_acceleration = base_acceleration or scenario.base_acceleration
    accel_noise, velocity_noise = (_noise(flag, value) for flag, value in (("--accel-noise", accel_noise),
                                                                          ("--velocity-noise", velocity_noise)))
    if accel_noise > 0 and base_acceleration != "measured":
        raise FlexbaseError(
            "--accel-noise: acts only on a measured base acceleration; add --base-acceleration measured"
        )
    if torque_limit is not None:
        torque_limit = check_finite_positive("--torque-limit", per_axis("--torque-limit", torque_limit,
                                                                        scenario.robot.n))
    rates = [_rate(r) for r in control_rates] if control_rates else [scenario.control_rate]
    settings = {"base_acceleration": base_acceleration, "accel_noise": accel_noise, "velocity_noise": velocity_noise,
                "torque_limit": torque_limit if torque_limit is not None else scenario.torque_limit}
    variants = {}
    for c in controllers:
        for rate in rates:
            substeps = max(scenario.substeps, math.ceil(PLANT_RATE / rate - 1e-9))
            try:
                variants[c, rate] = scenario.replace(controller=c, control_rate=rate, substeps=substeps, **settings)
            except FlexbaseError as exc:  # the rate gives no whole number of steps, or too many
                if not str(exc).startswith("control_rate: "):
                    raise
                raise FlexbaseError(f"--control-rates: {str(exc).removeprefix('control_rate: ')}") from None
    rng = np.random.default_rng(seed)
    tasks, draws = {}, {}
    for i in range(samples):
        robot, factors = perturb(model, model_error_pct / 100.0, rng)
        rate = rates[int(rng.integers(len(rates)))]
        noise_seed = int(rng.integers(2**31 - 1))
        draws[i] = {"sample": i, "control_rate": float(rate), "noise_seed": noise_seed, **factors}
        for c in controllers:
            tasks[f"{i:06d}-{c}"] = {"scenario": variants[c, rate].replace(seed=noise_seed), "controller_robot": robot,
                                     "sample": i, "controller": c}
    return tasks, draws


def _noise(flag: str, value) -> float:
    """A noise standard deviation given by ``flag``: a finite number >= 0."""
    value = scalar(flag, value)
    if value < 0:
        raise FlexbaseError(f"{flag}: must be >= 0, got {value:g}")
    return value


def _rate(value) -> float:
    """A control rate of ``--control-rates`` [Hz]: high enough that the plant keeps its 1 ms step
    (:data:`PLANT_RATE`) within :data:`flexbase.loop.scenario.MAX_SUBSTEPS` substeps."""
    rate = scalar("--control-rates", value)
    least = PLANT_RATE / MAX_SUBSTEPS
    if not rate >= least:
        raise FlexbaseError(f"--control-rates: {rate:g} Hz is below {least:g} Hz, where the plant's "
                            f"{1e3 / PLANT_RATE:g} ms step takes {MAX_SUBSTEPS} substeps per control step; allowed: "
                            f"rates >= {least:g} Hz")
    return rate


def robustness(
    scenario: Scenario,
    out,
    controllers=CONTROLLERS,
    samples: int = 20,
    seed: int = 0,
    model_error_pct: float = 10.0,
    control_rates=None,
    accel_noise: float = 0.0,
    velocity_noise: float = 0.0,
    base_acceleration: str | None = None,
    torque_limit=None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    plots: bool = True,
    identified: Robot | None = None,
) -> pd.DataFrame:
    """Run the study (module docstring) and write ``table.parquet``, ``table.csv``, ``summary.json``,
    ``distributions.png``.

    Parameters
    ----------
    scenario : Scenario
        The nominal run (a planar robot).
    out : str or Path
        Output folder.
    controllers : sequence of str
    samples : int
        Monte Carlo samples; each runs every controller.
    seed : int
        Seed of every draw.
    model_error_pct : float
        Half-width of the model parameter factors [%] (10 = factors in 0.9 .. 1.1), in [0, 100).
    control_rates : sequence of float, optional
        Control rates drawn from [Hz] (default: the scenario's).
    accel_noise, velocity_noise : float
        Standard deviations of the measurement noise [m/s^2], [m/s].
    base_acceleration : str, optional
        ``model`` or ``measured`` (default: the scenario's).
    torque_limit : float or sequence, optional
        Joint torque bound [N m].
    workers, scheduler
        As for :func:`flexbase.analysis.execute.run_tasks`.
    identified : Robot, optional
        The controllers' model to perturb instead of the plant's robot (module docstring).

    Returns
    -------
    DataFrame
        The table: one row per sample and controller, in that order.
    """
    tasks, draws = plan(
        scenario,
        controllers,
        samples,
        seed,
        model_error_pct,
        control_rates,
        accel_noise,
        velocity_noise,
        base_acceleration,
        torque_limit,
        identified,
    )
    check_workers(workers)
    root = prepare_dir(out)
    bar = Progress(f"robustness {scenario.name}", len(tasks)) if progress else None
    results = {}
    for key, value, lost in run_tasks(run_sample, tasks, workers, scheduler):
        results[key] = value if lost is None else {"summary": None, "error": lost}
        if bar:
            bar.update(results[key]["error"] is not None)
    rows = []
    for key, task in tasks.items():
        summary = dict(results[key]["summary"] or {})
        summary.pop("wall_time_s", None)
        summary.pop("compile_time_s", None)
        summary.pop("controller", None)
        for k, v in summary.items():  # lists and tables (crossings, locked joints, ...) as JSON text in one cell
            if isinstance(v, (list, dict)):
                summary[k] = json.dumps(v)
        rows.append(
            {**draws[task["sample"]], "controller": task["controller"], "error": results[key]["error"] or "", **summary}
        )
    frame = pd.DataFrame(rows)
    for key in (
        "completed",
        *(m for m, _, _ in METRICS),
    ):  # read by the summary and figure: NaN if no run has a summary
        if key not in frame:
            frame[key] = np.nan
    for name, write in (("table.parquet", frame.to_parquet), ("table.csv", frame.to_csv)):
        with atomic(root / name) as tmp:
            write(tmp, index=False)
    summary = _summary(scenario, frame, controllers, seed, samples, model_error_pct)
    summary["controller_model"] = scenario.robot.name if identified is None else identified.name
    write_json(root / "summary.json", summary)
    if plots:
        _figure(scenario, frame, controllers, root / "distributions.png")
    return frame


def _summary(scenario, frame, controllers, seed, samples, model_error_pct) -> dict:
    per = {}
    for c in controllers:
        rows = frame[frame.controller == c]
        ok = rows[rows.completed == True]  # noqa: E712 (NaN for errors)
        per[c] = {"completed_share": len(ok) / len(rows), "errors": int((rows.error != "").sum())}
        for key, _, _ in METRICS:
            values = ok[key].to_numpy(dtype=float)
            per[c][key] = (
                {"median": float(np.median(values)), "p90": float(np.percentile(values, 90))} if len(values) else None
            )
    return {
        "scenario": scenario.name,
        "seed": seed,
        "samples": samples,
        "model_error_pct": float(model_error_pct),
        "controllers": per,
    }


def _figure(scenario, frame, controllers, path) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(METRICS), figsize=(4.2 * len(METRICS), 4.6), constrained_layout=True)
    rng = np.random.default_rng(0)  # horizontal jitter of the dots only
    for ax, (key, label, scale) in zip(axes, METRICS):
        data, names = [], []
        for c in controllers:
            rows = frame[(frame.controller == c) & (frame.completed == True)]  # noqa: E712
            data.append(np.maximum(rows[key].to_numpy(dtype=float) * scale, 1e-12))
            share = (frame[frame.controller == c].completed == True).mean()  # noqa: E712
            names.append(f"{c}\n{100 * share:.0f}% completed")
        ax.boxplot([d if len(d) else [np.nan] for d in data], tick_labels=names, showfliers=False)
        for j, d in enumerate(data):
            ax.plot(j + 1 + rng.uniform(-0.15, 0.15, len(d)), d, ".", alpha=0.5, ms=4)
        ax.set_yscale("log")
        ax.set(ylabel=label, title=label.split(" [")[0] + " (completed runs)")
        ax.tick_params(axis="x", labelsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(f"robustness of {scenario.name}: {len(frame.groupby('sample'))} samples")
    with atomic(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
