"""``flexbase reproduce``: the paper's two simulations with the paper's method and its baselines, and real robots."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..loop.scenario import load_scenario
from ..loop.simulate import print_progress, simulate
from ..results.io import write_run
from ..results.plots import comparison_figure
from ..results.store import check_out, prepare_dir, write_text

SCENARIOS = ("paper-slow", "paper-fast")
CONTROLLERS = ("pinv-vs", "pinv", "extended-jacobian")
#: The methods of README "Beyond the paper", compared with the paper's pinv-vs, and the optimum (SPEC section 9).
BEYOND = ("pinv-vs", "pinv-bvs", "pinv-bvs-sd", "pinv-bvs-sd-replan", "optimal")
#: Real robots (example-robot-data arms on an elastic mount, gravity on), each with its own controller on both plants.
REAL = ("panda-mount-line", "xarm7-mount-line", "xarm7-mount-knock", "panda-mount-waypoints")
PLANTS = ("pinocchio", "mujoco")
#: Path types other than the line (SPEC section 8) on paper-3r, and the controllers compared on them: the paper's,
#: none, and the recommended one (whose shaping smooths a curve).
PATHS = ("paper-3r-circle", "paper-3r-trajectory")
PATH_CONTROLLERS = ("pinv-vs", "pinv", "pinv-bvs-sd-zvd")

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
#: The Beyond-the-paper table adds the distance from the geometric path and the arrival at the end point.
BEYOND_TABLE = TABLE[:6] + (
    ("max_path_error_m", "max distance from path [mm]", 1e3, "{:.2e}"),
    ("path_end_time_s", "end point reached [s]", 1.0, "{:.3f}"),
) + TABLE[7:]
#: The real-robot table: both plants, the vibration about the equilibrium next to the deflection.
REAL_TABLE = TABLE[:1] + (("plant", "plant", None, "{}"),) + TABLE[1:3] + (
    ("peak_base_vibration_m", "peak vibration [mm]", 1e3, "{:.4f}"),
    ("residual_base_vibration_m", "residual vibration [mm]", 1e3, "{:.4f}"),
) + TABLE[3:4] + TABLE[5:8]


#: A run that does not complete is run again from SPREAD_RUNS starts (initial.q) perturbed by SPREAD_RAD [rad]
#: (seeded, SPREAD_SEED): where its end moves by more than a control step, what follows its divergence is rounding
#: noise that differs between CPUs (paper-fast's extended-jacobian ends anywhere from 1.3 to 2.7 s for starts
#: 1e-14 rad apart), and the report gives the window of ends and the sign changes every run shares instead.
SPREAD_RUNS, SPREAD_RAD, SPREAD_SEED = 4, 1e-13, 0
#: The columns a rounding-sensitive divergence leaves machine-dependent (shown as a dash).
SENSITIVE = ("peak_base_deflection_m", "residual_base_deflection_m", "peak_base_vibration_m",
             "residual_base_vibration_m", "max_tip_error_m", "rms_tip_error_m", "max_path_error_m",
             "path_end_time_s", "max_joint_speed_rad_s")


def robust(scenario, result, summary: dict) -> dict:
    """``summary`` of ``result`` as the report shows it: unchanged if the run completed or its end is reproducible;
    otherwise (see :data:`SPREAD_RUNS`) ``t_end`` the window of ends, ``singularity_crossings_s`` the sign changes
    all the perturbed runs share, the :data:`SENSITIVE` columns a dash."""
    if result.completed:
        return summary
    rng = np.random.default_rng(SPREAD_SEED)
    others = [simulate(scenario.replace(q0=scenario.q0 + rng.normal(0.0, SPREAD_RAD, scenario.q0.shape))).summary()
              for _ in range(SPREAD_RUNS)]
    ends = [summary["t_end"], *(o["t_end"] for o in others)]
    if max(ends) - min(ends) <= scenario.dt:
        return summary
    shared = []
    for i, t in enumerate(summary["singularity_crossings_s"]):
        if not all(len(o["singularity_crossings_s"]) > i and abs(o["singularity_crossings_s"][i] - t) <= scenario.dt
                   for o in others):
            break
        shared.append(t)
    return {**summary, **dict.fromkeys(SENSITIVE, "–"),
            "t_end": f"{min(ends):.2f}–{max(ends):.2f} (rounding-sensitive)",
            "singularity_crossings_s": ", ".join(f"{t:.3f}" for t in shared) + ", then rounding-sensitive"}


def _cell(summary: dict, key: str, scale, fmt: str) -> str:
    value = summary[key]
    if value is None:
        return "never"
    if isinstance(value, str):
        return value
    if key == "singularity_crossings_s":
        return ", ".join(f"{v:.3f}" for v in value) or "none"
    return fmt.format(value * scale if scale is not None else value)


def _task(scenario, summaries) -> str:
    """One line on a real-robot scenario's task: its path type, payloads, disturbances, waypoint errors."""
    parts = [f"Path: {scenario.path_type}"]
    for p in scenario.payloads:
        until = "the end" if p.release is None else f"{p.release:g} s"
        parts.append(f"payload {p.body.mass:g} kg ({'known' if p.known else 'unknown'} to the controller) "
                     f"from {p.attach:g} s to {until}")
    for d in scenario.disturbances:
        parts.append(f"disturbance on the {d.on}: [{', '.join(f'{f:g}' for f in d.force)}] (N or N m) "
                     f"from {d.start:g} s for {d.duration:g} s")
    errors = [e for s in summaries for e in s["waypoint_errors_m"] if e is not None]
    if errors:
        parts.append(f"largest waypoint error (both plants) {max(errors) * 1e3:.2e} mm")
    return "; ".join(parts) + "."


def table(summaries: list[dict], columns=TABLE) -> str:
    """A Markdown table of summary metrics, one row per run; ``columns`` as :data:`TABLE`."""
    head = "| " + " | ".join(h for _, h, _, _ in columns) + " |"
    rule = "|" + "---|" * len(columns)
    rows = ["| " + " | ".join(_cell(s, k, sc, f) for k, _, sc, f in columns) + " |" for s in summaries]
    return "\n".join([head, rule, *rows])


def reproduce(out: str | Path, controllers=CONTROLLERS, scenarios=SCENARIOS, progress: bool = True, beyond=BEYOND,
              real=REAL, paths=PATHS) -> Path:
    """Run every scenario with every controller; write runs, comparison figures and ``report.md``.

    ``beyond`` (the methods of README "Beyond the paper") get their own
    section, table and figure per scenario; runs shared with ``controllers`` are not repeated.
    ``real`` scenarios run with their own controller on both plants (folders ``CONTROLLER`` and
    ``CONTROLLER-mujoco``), in a section of their own with a vibration figure.  ``paths`` scenarios (other path
    types) run with :data:`PATH_CONTROLLERS`, a table and figure each.

    Returns
    -------
    Path
        The report's path.
    """
    root = prepare_dir(out)
    def folder(name: str, ctrl: str, plant: str) -> Path:
        return root / name / (ctrl if plant == "pinocchio" else f"{ctrl}-{plant}")

    for name in scenarios:  # every run folder checked before the first run, not after it
        for ctrl in (*controllers, *beyond):
            check_out(folder(name, ctrl, "pinocchio"))
    for name in real:
        for plant in PLANTS:
            check_out(folder(name, load_scenario(name).controller, plant))
    for name in paths:
        for ctrl in PATH_CONTROLLERS:
            check_out(folder(name, ctrl, "pinocchio"))
    lines = [
        "# flexbase reproduction of Hara, Fukazu, Kanamiya and Sato",
        "",
        "Made by `flexbase reproduce`.  Robot `paper-3r` (SPEC section 2); the paper's gains (SPEC section 3);",
        "pinocchio plant, RK4 at 1 ms, control at 1 kHz with the model-predicted base acceleration.",
        "Residual deflection: max |base deflection| over the last 1 s of the run (2-3 s after the path ends).",
        f"A run that did not complete was run again from {SPREAD_RUNS} starts {SPREAD_RAD:g} rad apart: where its",
        "end moved, the table gives the window of ends, the det J_vs sign changes all runs share, and '–' for the",
        "numbers that depend on the CPU's rounding (they differ between machines).",
        "",
    ]
    runs = {}

    def run(name: str, ctrl: str, plant: str = "pinocchio"):
        if (name, ctrl, plant) not in runs:
            scenario = load_scenario(name).replace(controller=ctrl, plant=plant)
            result = simulate(scenario, progress=print_progress(f"{name} {ctrl} {plant}") if progress else None)
            runs[name, ctrl, plant] = result, robust(scenario, result, write_run(result, folder(name, ctrl, plant)))
        return runs[name, ctrl, plant]

    def section(name: str, ctrls, figure: str, title: str, heading: str, caption: str, columns) -> list[str]:
        T = load_scenario(name).duration
        results, summaries = zip(*(run(name, ctrl) for ctrl in ctrls))
        comparison_figure(results, root / name / figure, f"{name}: {title} (T = {T:g} s)")
        return [
            f"{heading} {name} (T = {T:g} s)",
            "",
            table(summaries, columns),
            "",
            f"![{caption}]({name}/{figure})",
            "",
        ]

    for name in scenarios:
        lines += section(name, controllers, "base_deflection.png", "base deflection", "##", "base deflection", TABLE)
    if beyond:
        lines += [
            "## Beyond the paper",
            "",
            'The methods of README "Beyond the paper" against the paper\'s pinv-vs, same plant, scenario and sampling;',
            "`optimal` is the optimum of SPEC section 9 (tip on the path, least vibration energy; solved by Crocoddyl",
            "before the run, applied with its feedback gains): how far the online laws are from the best possible.",
            "Distance from path: from the tip to the geometric line (the replanned timing changes when the tip is "
            "where).",
            "",
        ]
        for name in scenarios:
            lines += section(name, beyond, "beyond_deflection.png", "beyond the paper", "###",
                             "base deflection, beyond the paper", BEYOND_TABLE)
    if real:
        lines += [
            "## Real robots",
            "",
            "Unmodified example-robot-data arms on a declared elastic mount (`[mount]`, SPEC section 7), gravity on,",
            "started at the base's static equilibrium xi_eq; grippers locked.  Each scenario's controller on both "
            "plants.",
            "Vibration: the translational part of xi - xi_eq (the deflection includes the static sag).",
            "",
        ]
        for name in real:
            scenario = load_scenario(name)
            results, summaries = zip(*(run(name, scenario.controller, plant) for plant in PLANTS))
            comparison_figure(
                results,
                root / name / "vibration.png",
                f"{name}: base vibration (T = {scenario.duration:g} s)",
                vibration=True,
            )
            robot = scenario.robot
            locked = ", ".join(f"{j} = {v:g}" for j, v in robot.locked.items()) or "none"
            lines += [f"### {name} (T = {scenario.duration:g} s)", "",
                      f"Mount axes {', '.join(robot.mount.axes)}; base equilibrium xi_eq = "
                      f"[{', '.join(f'{v:.6g}' for v in scenario.xi_eq)}] (m or rad); locked joints: {locked}.",
                      _task(scenario, summaries), "",
                      table(summaries, REAL_TABLE), "", f"![base vibration]({name}/vibration.png)", ""]
    if paths:
        lines += [
            "## Other paths",
            "",
            "Path types beyond the paper's line (a circle, a planner's trajectory file; SPEC section 8) on paper-3r,",
            "the paper's gains.  Distance from path: from the tip to the geometric path (the arc; the curve through",
            "the file's samples).  The recommended pinv-bvs-sd-zvd shapes the whole reference: it reaches the end",
            "later by the shaper's duration and cuts inside a curve.",
            "",
        ]
        for name in paths:
            lines += section(name, PATH_CONTROLLERS, "base_deflection.png", "base deflection", "###",
                             "base deflection", BEYOND_TABLE)
    report = root / "report.md"
    write_text(report, "\n".join(lines))
    return report
