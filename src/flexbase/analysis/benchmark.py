"""``flexbase benchmark``: every method on every shipped scenario, with the same metrics, stored as it goes.

Cases.  For every scenario named (default: every shipped one) the variants
are the scenario as shipped and, for a robot with gravity, the same without
it (planar chains move in a horizontal plane: no gravity variant).  Every
method runs every variant on the ``pinocchio`` plant; the recommended
controller also on ``mujoco``.  Every method also runs ``draws`` (default :data:`DRAWS`) seeded
draws of a controller model off by up to +-:data:`MODEL_ERROR_PCT` % (planar
chains: :func:`flexbase.analysis.robustness.perturb`, masses, inertias, K_b,
D_b; other robots: K_b and D_b only) on the scenario as shipped: the
robustness column is the median residual of those draws.  The scenarios'
``[gains]`` are used as they are; gains they leave out come from the gain
rule (:mod:`flexbase.controllers.gain_rule`).

Every finished case is stored at once as ``OUT/cases/<case_id>.json`` (with
the source hash of the code that ran it): an interrupted benchmark resumes,
and cases stored by other code run again.  ``OUT/benchmark.md`` (the tables,
:func:`markdown`) and ``OUT/benchmark.png`` are written from the stored cases.

Metrics (per case, :func:`case_metrics`): completion; peak and residual
vibration (the translational base deflection about the start's equilibrium,
SPEC section 7; the residual over the last :data:`flexbase.loop.metrics.RESIDUAL_WINDOW_S`);
settling time (the last time the vibration is above 5 % of its peak; None if
it still is at the end); the vibration energy integral sum E dt (E the base's
vibration energy that ``optimal`` minimises, :mod:`flexbase.optimal.energy`);
max tip error and max distance from the path; peak |tau|; the actuator energy
integral sum |tau . dq| dt.  Each row gives its peak, residual and vibration
energy as ratios to ``pinv``'s (the floor) and, where ``optimal`` ran (it is
one of the default methods), to the optimum's (the ceiling).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from .._jit import source_hash
from ..controllers import controllers
from ..errors import FlexbaseError
from ..loop.metrics import RESIDUAL_WINDOW_S, translational
from ..loop.scenario import builtin_scenarios, load_scenario
from ..loop.simulate import simulate
from ..progress import Progress
from ..results.store import RecordStore, atomic, conforms, prepare_dir, safe_name, write_json, write_text
from .execute import check_workers, run_stored
from .robustness import perturb

#: Seeded model-error draws per method and scenario (default), their half-width [%] and seed.
DRAWS, MODEL_ERROR_PCT, SEED = 5, 10.0, 0
#: Most draws per method and scenario (each is a closed-loop run).
MAX_DRAWS = 1000
#: Settling threshold as a fraction of the peak vibration.
SETTLE_FRACTION = 0.05
#: The reference method of the ratios (the floor), and the optimum's (the ceiling).
REFERENCE, OPTIMUM = "pinv", "optimal"
#: The metrics given as ratios, by the name of their ratio.
RATIOS = {"peak_vibration": "peak_vibration_m", "residual_vibration": "residual_vibration_m",
          "vibration_energy": "vibration_energy_Js"}
#: The recommended controller's targets (issue 11): tip within TIP_BOUND_M of the path, residual at most
#: RESIDUAL_SHARE of pinv's, and on paper-fast a peak at most PEAK_SHARE of pinv-vs's.
TIP_BOUND_M, RESIDUAL_SHARE, PEAK_SHARE = 1e-3, 0.5, 0.6


def recommended() -> str:
    """The name of the one controller declared ``recommended``."""
    names = [n for n, law in controllers().items() if law.recommended]
    if len(names) != 1:
        raise RuntimeError(f"exactly one controller must be recommended, found {names}")
    return names[0]


#: The kind of each metric of :func:`case_metrics` (:data:`flexbase.results.store.KINDS`); a run without samples
#: has only the first three (a stored case's check).
METRIC_KINDS = {
    "completed": "bool",
    "status": "string",
    "message": "string",
    "t_end": "number",
    "peak_vibration_m": "number",
    "residual_vibration_m": "number",
    "settling_time_s": "number or null",
    "vibration_energy_Js": "number",
    "max_tip_error_m": "number",
    "max_path_error_m": "number",
    "path_end_time_s": "number or null",
    "peak_torque_Nm": "number",
    "energy_J": "number",
    "wall_time_s": "number",
    "g_b": "matrix or null",
}


def is_case_metrics(metrics) -> bool:
    """Whether ``metrics`` is what :func:`case_metrics` makes (:data:`METRIC_KINDS`)."""
    short = dict(list(METRIC_KINDS.items())[:3])
    return conforms(metrics, METRIC_KINDS) or conforms(metrics, short) and metrics["completed"] is False


def case_metrics(result, robot) -> dict:
    """The benchmark's metrics of one run (module docstring), SI units; ``robot`` the plant's
    (:class:`~flexbase.robots.model.Robot`, for the vibration energy)."""
    from ..dynamics.pinocchio import build_pinocchio
    from ..optimal.energy import VibrationEnergy

    s = result.summary()
    t = result.t
    if len(t) == 0:
        return {"completed": False, "status": s["status"], "message": s["message"]}
    vib = translational(result, about=result.info.xi_eq)
    peak = float(vib.max())
    above = np.flatnonzero(vib > SETTLE_FRACTION * peak)
    settle = 0.0 if not above.size else (None if above[-1] == len(t) - 1 else float(t[above[-1] + 1]))
    window = t >= t[-1] - RESIDUAL_WINDOW_S
    power = np.abs(np.sum(result.tau * result.dq, axis=1))
    vibration = VibrationEnergy(build_pinocchio(robot), result.info.xi_eq, result.q[0])
    x = np.hstack([result.xi, result.q, result.vb, result.dq])
    return {
        "completed": s["completed"],
        "status": s["status"],
        "message": s["message"],
        "t_end": s["t_end"],
        "peak_vibration_m": peak,
        "residual_vibration_m": float(vib[window].max()),
        "settling_time_s": settle,
        "vibration_energy_Js": float(np.sum(vibration.values(x)) * result.info.dt),
        "max_tip_error_m": s["max_tip_error_m"],
        "max_path_error_m": s["max_path_error_m"],
        "path_end_time_s": s["path_end_time_s"],
        "peak_torque_Nm": float(np.abs(result.tau).max()),
        "energy_J": float(np.sum(power) * result.info.dt),
        "wall_time_s": s["wall_time_s"],
        "g_b": result.info.G_b.tolist(),
    }


def run_case(case: dict) -> dict:
    """Simulate one case; the stored record (``case_id``, ``summary`` (its metrics) or None, ``error``, ``source``)."""
    record = {"case_id": case["case_id"], "summary": None, "error": None, "source": source_hash()}
    try:
        result = simulate(case["scenario"], controller_robot=case.get("controller_robot"))
        record["summary"] = case_metrics(result, case["scenario"].robot)
    except Exception as exc:  # recorded with the case; the benchmark goes on
        record["error"] = f"{type(exc).__name__}: {exc}".splitlines()[0]
    return record


def failed(record: dict) -> bool:
    """Whether a case failed: it raised (its record holds an ``error``) and gave no result.  A run that diverged is a
    result (its row says it did not complete), counted apart (``incomplete``)."""
    return record["error"] is not None


def _perturb(robot, fraction: float, rng: np.random.Generator):
    """The controller's model off by factors in 1 +- fraction (module docstring)."""
    if robot.planar is not None:
        return perturb(robot, fraction, rng)[0]
    f = rng.uniform(1.0 - fraction, 1.0 + fraction, 2)
    return replace(robot, K_b=robot.K_b * f[0], D_b=robot.D_b * f[1])


def variants(scenario) -> dict[str, object]:
    """The scenario as shipped and, for a robot with gravity, without it: label -> Scenario."""
    out = {scenario.name: scenario}
    if np.any(scenario.robot.gravity):
        out[f"{scenario.name} (no gravity)"] = scenario.replace(robot=replace(scenario.robot, gravity=np.zeros(3)))
    return out


def plan(scenarios: list, methods: list, draws: int) -> dict[str, dict]:
    """The cases (case_id -> case), all validated before anything runs.

    ``draws`` robustness draws per method and scenario.
    """
    best = recommended()
    cases = {}
    for scenario in scenarios:
        rng = np.random.default_rng(SEED)
        robots = [_perturb(scenario.robot, MODEL_ERROR_PCT / 100.0, rng) for _ in range(draws)]
        for label, variant in variants(scenario).items():
            for method in methods:
                for plant in ("pinocchio", "mujoco") if method == best else ("pinocchio",):
                    case_id = f"{safe_name(label)}--{method}--{plant}"
                    cases[case_id] = {
                        "case_id": case_id,
                        "scenario": variant.replace(controller=method, plant=plant),
                        "label": label,
                        "name": scenario.name,
                        "method": method,
                        "plant": plant,
                        "draw": None,
                    }
        for method in methods:
            for i, robot in enumerate(robots):
                case_id = f"{safe_name(scenario.name)}--{method}--draw{i}"
                cases[case_id] = {
                    "case_id": case_id,
                    "scenario": scenario.replace(controller=method),
                    "controller_robot": robot,
                    "label": scenario.name,
                    "name": scenario.name,
                    "method": method,
                    "plant": "pinocchio",
                    "draw": i,
                }
    return cases


def resolve_inputs(names, methods) -> tuple[list, list]:
    """Scenarios (default: every shipped one) and methods (default: every controller), checked."""
    scenarios = [load_scenario(n) for n in (names or sorted(builtin_scenarios()))]
    known = controllers()
    methods = list(methods or known)
    for m in methods:
        if m not in known:
            raise FlexbaseError(f"--methods: unknown {m!r}; allowed: {', '.join(known)}")
    methods = [REFERENCE, "pinv-vs"] + [m for m in methods if m not in (REFERENCE, "pinv-vs")]
    return scenarios, methods


def benchmark(
    names=None,
    methods=None,
    out="results/benchmark",
    workers=None,
    scheduler=None,
    progress=True,
    plots=True,
    draws=None,
) -> dict:
    """Run (or resume) the benchmark and write ``benchmark.md``, ``benchmark.json`` and ``benchmark.png`` in ``out``.

    Returns
    -------
    dict
        ``rows`` (one per scenario variant, plant and method: the metrics, the
        ratios to pinv and the robustness median), ``targets`` (the
        recommended controller's checks), ``cases``, ``skipped_already_stored``, ``errors`` (cases that
        :func:`failed`: the count the progress line calls failed) and ``incomplete`` (runs that did not complete).
    """
    draws = DRAWS if draws is None else draws
    if isinstance(draws, bool) or not isinstance(draws, int) or not 0 <= draws <= MAX_DRAWS:
        raise FlexbaseError(f"--draws: must be a whole number from 0 to {MAX_DRAWS}, got {draws!r}")
    check_workers(workers)
    scenarios, methods = resolve_inputs(names, methods)
    cases = plan(scenarios, methods, draws)
    root = prepare_dir(out)
    store = RecordStore(root / "cases", source_hash(), is_case_metrics)
    records, _ = store.scan(cases)
    done = set(records)
    todo = {k: c for k, c in cases.items() if k not in done}
    bar = Progress("benchmark", len(todo)) if progress and todo else None

    def counted(record):
        if bar:
            bar.update(failed(record))

    run_stored(run_case, store, todo, records, workers, scheduler, on_record=counted)
    rows = table(cases, records, methods)
    checks = targets(rows, methods)
    result = {
        "rows": rows,
        "targets": checks,
        "recommended": recommended(),
        "cases": len(cases),
        "skipped_already_stored": len(done),
        "errors": sum(failed(r) for r in records.values()),
        "incomplete": sum(not failed(r) and not r["summary"]["completed"] for r in records.values()),
        "draws": draws,
        "model_error_pct": MODEL_ERROR_PCT,
        "seed": SEED,
    }
    write_json(root / "benchmark.json", result, indent=1)
    write_text(root / "benchmark.md", markdown(result))
    if plots:
        figure(rows, methods, root / "benchmark.png")
    return result


def table(cases: dict, records: dict, methods: list) -> list[dict]:
    """One row per (scenario variant, plant, method): the case's metrics, their ratios to pinv's (``*_ratio``) and
    to the optimum's (``*_to_optimum``, None where ``optimal`` did not run or did not complete; :data:`RATIOS`),
    robustness median."""
    rows = []
    nominal = {(c["label"], c["plant"], c["method"]): records[k] for k, c in cases.items() if c["draw"] is None}

    def summary_of(label, plant, method) -> dict:
        record = nominal.get((label, plant, method)) or nominal.get((label, "pinocchio", method))
        return (record or {}).get("summary") or {}

    for (label, plant, method), record in nominal.items():
        m = dict(record["summary"] or {"completed": False, "status": "error", "message": record["error"]})
        ref, opt = summary_of(label, plant, REFERENCE), summary_of(label, plant, OPTIMUM)
        opt = opt if opt.get("completed") else {}
        for name, key in RATIOS.items():
            for suffix, base in (("ratio", ref), ("to_optimum", opt)):
                m[f"{name}_{suffix}"] = m[key] / base[key] if m.get(key) is not None and base.get(key) else None
        draws = [
            records[k]["summary"]
            for k, c in cases.items()
            if c["draw"] is not None and c["label"] == label and c["method"] == method
        ]
        ok = [d["residual_vibration_m"] for d in draws if d and d["completed"]]
        m["robust_median_residual_m"] = float(np.median(ok)) if draws and len(ok) == len(draws) else None
        m["robust_completed"] = f"{len(ok)}/{len(draws)}" if draws else None
        rows.append({"scenario": label, "plant": plant, "method": method, **m})
    order = {m: i for i, m in enumerate(methods)}
    rows.sort(key=lambda r: (r["scenario"], r["plant"] != "pinocchio", order[r["method"]]))
    return rows


def meets(row: dict, rows: list[dict]) -> list[str]:
    """Why ``row`` misses the recommended controller's targets (empty: it meets them), with the numbers."""
    why = []
    if not row["completed"]:
        return [f"did not complete ({row.get('message') or row['status']})"]
    if row["max_path_error_m"] > TIP_BOUND_M:
        why.append(f"path error {1e3 * row['max_path_error_m']:.3g} mm > {1e3 * TIP_BOUND_M:g} mm")
    ratio = row.get("residual_vibration_ratio")
    if ratio is None or ratio > RESIDUAL_SHARE:
        why.append(
            f"residual {'n/a' if ratio is None else f'{100 * ratio:.0f} %'} of pinv's > {100 * RESIDUAL_SHARE:.0f} %"
        )
    if row["scenario"] == "paper-fast":
        vs = next(
            (
                r
                for r in rows
                if r["scenario"] == row["scenario"] and r["method"] == "pinv-vs" and r["plant"] == "pinocchio"
            ),
            None,
        )
        if vs and vs.get("peak_vibration_m"):
            share = row["peak_vibration_m"] / vs["peak_vibration_m"]
            if share > PEAK_SHARE:
                why.append(f"peak {100 * share:.0f} % of pinv-vs's > {100 * PEAK_SHARE:.0f} %")
    return why


def targets(rows: list[dict], methods: list) -> list[dict]:
    """The recommended controller's checks, one per scenario variant and plant."""
    best = recommended()
    return [
        {"scenario": r["scenario"], "plant": r["plant"], "method": best, "misses": meets(r, rows)}
        for r in rows
        if r["method"] == best
    ]


def _mm(value, digits=3) -> str:
    return "–" if value is None else f"{1e3 * value:.{digits}g}"


def _ratios(row: dict, name: str) -> str:
    """`` (63 %; 2.2x opt)``: the row's ratio ``name`` to pinv's and to the optimum's, those it has."""
    to_pinv, to_opt = row.get(f"{name}_ratio"), row.get(f"{name}_to_optimum")
    opt = [] if to_opt is None else [f"{to_opt:.2g}x opt" if to_opt < 100 else f"{to_opt:.0f}x opt"]
    parts = ([] if to_pinv is None else [f"{100 * to_pinv:.0f} %"]) + opt
    return f" ({'; '.join(parts)})" if parts else ""


def markdown(result: dict) -> str:
    """The text of ``benchmark.md``: one table per scenario variant, then the recommended controller's checks."""
    rows = result["rows"]
    lines = [
        "# flexbase benchmark",
        "",
        f"Every method on every scenario with the same metrics (`flexbase benchmark`; {result['cases']} cases). "
        f"Vibration: translational base deflection about the start's equilibrium [mm]; in brackets the ratios to "
        f"`{REFERENCE}` (the floor) and, as 'x opt', to `{OPTIMUM}` (the ceiling: SPEC section 9's optimum) where it "
        f"ran; vibration energy: sum E dt, E the base's vibration energy `{OPTIMUM}` minimises [mJ s]; "
        f"settling: last time above {100 * SETTLE_FRACTION:g} % of the peak [s]; energy: "
        f"sum |tau . dq| dt [J]; robust: "
        + (
            f"median residual of {result['draws']} seeded draws of a controller model "
            f"off by up to ±{result['model_error_pct']:g} % (seed {result['seed']})"
            if result["draws"]
            else "not run (--draws 0)"
        )
        + f". Recommended: `{result['recommended']}`. "
        f"targets: what keeps a method from the recommended controller's targets (complete, tip within "
        f"{1e3 * TIP_BOUND_M:g} mm of the path, residual ≤ {100 * RESIDUAL_SHARE:g} % of pinv's, on paper-fast "
        f"peak ≤ {100 * PEAK_SHARE:g} % of pinv-vs's). pinv and pinv-vs run on the pinocchio plant only: the MuJoCo "
        f"rows' ratios are to pinv on the pinocchio plant.",
        "",
    ]
    for scenario, plant in dict.fromkeys((r["scenario"], r["plant"]) for r in rows):
        lines += [
            f"## {scenario}, {plant} plant",
            "",
            "| method | completed | peak [mm] | residual [mm] | vibration energy [mJ s] | settling [s] "
            "| max tip error [mm] | max path error [mm] "
            "| peak torque [N m] | energy [J] | robust residual [mm] | targets |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in rows:
            if (r["scenario"], r["plant"]) != (scenario, plant):
                continue
            misses = meets(r, rows)
            if not r["completed"]:
                lines.append(
                    f"| {r['method']} | no: {r.get('message') or r['status']} | | | | | | | | | "
                    f"{_mm(r.get('robust_median_residual_m'))} | {'; '.join(misses)} |"
                )
                continue
            settle = "not settled" if r["settling_time_s"] is None else f"{r['settling_time_s']:.2f}"
            robust = (
                _mm(r.get("robust_median_residual_m"))
                if r.get("robust_completed") is None or r["robust_median_residual_m"] is not None
                else f"{r['robust_completed']} completed"
            )
            lines.append(
                f"| {r['method']} | yes | {_mm(r['peak_vibration_m'])}{_ratios(r, 'peak_vibration')} | "
                f"{_mm(r['residual_vibration_m'])}{_ratios(r, 'residual_vibration')} | "
                f"{_mm(r['vibration_energy_Js'])}{_ratios(r, 'vibration_energy')} | {settle} | "
                f"{_mm(r['max_tip_error_m'])} | {_mm(r['max_path_error_m'])} | {r['peak_torque_Nm']:.3g} | "
                f"{r['energy_J']:.3g} | {robust} | {'ok' if not misses else '; '.join(misses)} |"
            )
        lines.append("")
    lines += [
        f"## The recommended controller, `{result['recommended']}`",
        "",
        "| scenario | plant | meets the targets |",
        "|---|---|---|",
    ]
    for c in result["targets"]:
        lines.append(
            f"| {c['scenario']} | {c['plant']} | {'yes' if not c['misses'] else 'no: ' + '; '.join(c['misses'])} |"
        )
    return "\n".join(lines) + "\n"


def figure(rows: list[dict], methods: list, path: Path) -> None:
    """Peak and residual vibration of every method relative to pinv.

    One panel per scenario variant (pinocchio plant).
    """
    import matplotlib.pyplot as plt

    labels = list(dict.fromkeys(r["scenario"] for r in rows))
    fig, axes = plt.subplots(
        len(labels),
        1,
        figsize=(max(6.0, 0.8 * len(methods)), 2.6 * len(labels)),
        squeeze=False,
        constrained_layout=True,
    )
    x = np.arange(len(methods))
    for ax, label in zip(axes[:, 0], labels):
        by = {r["method"]: r for r in rows if r["scenario"] == label and r["plant"] == "pinocchio"}
        for j, (key, name) in enumerate((("peak_vibration_ratio", "peak"), ("residual_vibration_ratio", "residual"))):
            vals = [by.get(m, {}).get(key) if by.get(m, {}).get("completed") else np.nan for m in methods]
            ax.bar(x + (j - 0.5) * 0.38, [np.nan if v is None else v for v in vals], 0.38, label=name)
        for i, m in enumerate(methods):
            if not by.get(m, {}).get("completed"):
                ax.text(i, 1.0, "diverged", ha="center", rotation=90, fontsize=7)
        ax.axhline(1.0, color="k", lw=0.8)
        ax.axhline(RESIDUAL_SHARE, color="r", lw=0.8, ls="--")
        ax.set_yscale("log")
        ax.set_xticks(x, methods, rotation=30, ha="right", fontsize=8)
        ax.set(title=label, ylabel=f"/ {REFERENCE}")
        ax.grid(alpha=0.3, axis="y")
    axes[0, 0].legend(fontsize=8)
    with atomic(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
