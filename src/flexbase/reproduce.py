"""``flexbase reproduce``: the paper's two simulations with the paper's method and its baselines."""

from __future__ import annotations

from pathlib import Path

from .io import prepare_dir, write_run
from .plots import comparison_figure
from .scenario import load_scenario
from .simulate import print_progress, simulate

SCENARIOS = ("paper-slow", "paper-fast")
CONTROLLERS = ("pinv-vs", "pinv", "extended-jacobian")

#: report.md columns: (summary key, header, scale, format)
TABLE = (
    ("controller", "controller", None, "{}"),
    ("completed", "completed", None, "{}"),
    ("t_end", "t_end [s]", 1.0, "{:.3f}"),
    ("peak_base_deflection_m", "peak deflection [mm]", 1e3, "{:.3f}"),
    ("residual_base_deflection_m", "residual deflection [mm]", 1e3, "{:.4f}"),
    ("max_tip_error_m", "max tip error [mm]", 1e3, "{:.2e}"),
    ("rms_tip_error_m", "rms tip error [mm]", 1e3, "{:.2e}"),
    ("max_joint_speed_rad_s", "max joint speed [rad/s]", 1.0, "{:.3g}"),
    ("singularity_crossings_s", "det J_vs sign changes [s]", None, "{}"),
)


def _cell(summary: dict, key: str, scale, fmt: str) -> str:
    value = summary[key]
    if key == "singularity_crossings_s":
        return ", ".join(f"{v:.3f}" for v in value) or "none"
    return fmt.format(value * scale if scale is not None else value)


def table(summaries: list[dict]) -> str:
    """A Markdown table of summary metrics, one row per run."""
    head = "| " + " | ".join(h for _, h, _, _ in TABLE) + " |"
    rule = "|" + "---|" * len(TABLE)
    rows = ["| " + " | ".join(_cell(s, k, sc, f) for k, _, sc, f in TABLE) + " |" for s in summaries]
    return "\n".join([head, rule, *rows])


def reproduce(out: str | Path, controllers=CONTROLLERS, scenarios=SCENARIOS, progress: bool = True) -> Path:
    """Run every scenario with every controller; write runs, comparison figures and ``report.md``.

    Returns
    -------
    Path
        The report's path.
    """
    root = prepare_dir(out)
    lines = [
        "# flexbase reproduction of Hara, Fukazu, Kanamiya and Sato",
        "",
        "Made by `flexbase reproduce`.  Robot `paper-3r` (SPEC section 2); the paper's gains (SPEC section 3);",
        "pinocchio plant, RK4 at 1 ms, control at 1 kHz with the model-predicted base acceleration.",
        "Residual deflection: max |base deflection| over the last 1 s of the run (2-3 s after the path ends).",
        "",
    ]
    for name in scenarios:
        base = load_scenario(name)
        results, summaries = [], []
        for ctrl in controllers:
            scenario = base.replace(controller=ctrl)
            result = simulate(scenario, progress=print_progress(f"{name} {ctrl}") if progress else None)
            summaries.append(write_run(result, root / name / ctrl))
            results.append(result)
        comparison_figure(results, root / name / "base_deflection.png", f"{name}: base deflection (T = {base.duration:g} s)")
        lines += [f"## {name} (T = {base.duration:g} s)", "", table(summaries), "",
                  f"![base deflection]({name}/base_deflection.png)", ""]
    report = root / "report.md"
    report.write_text("\n".join(lines))
    return report
