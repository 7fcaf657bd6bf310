"""The ``flexbase`` command: a thin layer over the library."""

from __future__ import annotations

import argparse
import json
import os
import sys

from .errors import FlexbaseError


def _run(args) -> int:
    from .io import write_run
    from .scenario import load_scenario
    from .simulate import print_progress, simulate

    scenario = load_scenario(args.scenario)
    changes = {k: v for k, v in (("controller", args.controller), ("plant", args.plant)) if v is not None}
    if args.duration is not None:
        changes["duration"] = args.duration
    if changes:
        scenario = scenario.replace(**changes)
    out = args.out or os.path.join("results", f"{scenario.name}-{scenario.controller}-{scenario.plant}")
    result = simulate(scenario, progress=print_progress(f"{scenario.name} {scenario.controller}"))
    summary = write_run(result, out, plots=not args.no_plots)
    print(json.dumps({k: summary[k] for k in ("status", "t_end", "peak_base_deflection_m", "residual_base_deflection_m",
                                               "max_tip_error_m", "singularity_crossings_s")}))
    print(f"wrote {out}")
    if not result.completed:
        print(f"flexbase: run diverged: {result.message}", file=sys.stderr)
        return 3
    return 0


def _animate(args) -> int:
    from .animate import animate, still

    if args.at is not None:
        out = still(args.result_dir, args.at, args.out or os.path.join(args.result_dir, f"still-{args.at:g}s.png"))
        print(f"wrote {out}")
    else:
        out, frames = animate(args.result_dir, args.out or os.path.join(args.result_dir, "animation.gif"))
        print(f"wrote {out} ({frames} frames)")
    return 0


def _reproduce(args) -> int:
    from .reproduce import reproduce

    report = reproduce(args.out)
    print(f"wrote {report}")
    return 0


def catalogue() -> dict:
    """Presets, scenarios and controllers, as ``flexbase list --json`` prints them."""
    from .controllers import CONTROLLERS
    from .model import PRESETS
    from .scenario import builtin_scenarios, scenario_description

    return {
        "presets": [{"name": n, "description": d} for n, (_, d) in PRESETS.items()],
        "scenarios": [{"name": n, "description": scenario_description(p)} for n, p in sorted(builtin_scenarios().items())],
        "controllers": [{"name": n, "description": m.DESCRIPTION} for n, m in CONTROLLERS.items()],
    }


def _list(args) -> int:
    cat = catalogue()
    if args.json:
        print(json.dumps(cat, indent=2))
        return 0
    for group, items in cat.items():
        print(f"{group}:")
        for item in items:
            print(f"  {item['name']:<26} {item['description']}")
    return 0


def parser() -> argparse.ArgumentParser:
    """The argument parser of the ``flexbase`` command."""
    from .controllers import CONTROLLERS
    from .scenario import PLANTS

    p = argparse.ArgumentParser(prog="flexbase", description="Redundant manipulators on flexible bases: dynamics, control, simulation.")
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="simulate one scenario in closed loop")
    run.add_argument("scenario", help="scenario name (flexbase list) or path to a scenario .toml")
    run.add_argument("--controller", choices=list(CONTROLLERS))
    run.add_argument("--plant", choices=PLANTS)
    run.add_argument("--duration", type=float, help="path duration T [s] (overrides the file)")
    run.add_argument("--out", help="output folder (default results/SCENARIO-CONTROLLER-PLANT)")
    run.add_argument("--no-plots", action="store_true", help="skip figure.png")
    run.set_defaults(func=_run)
    rep = sub.add_parser("reproduce", help="the paper's simulations with pinv-vs, pinv and extended-jacobian, and report.md")
    rep.add_argument("--out", default="results", help="output folder (default results)")
    rep.set_defaults(func=_reproduce)
    ani = sub.add_parser("animate", help="animate a run (arm, exaggerated base deflection, path, tip trace)")
    ani.add_argument("result_dir", metavar="RESULT_DIR", help="a folder written by flexbase run")
    ani.add_argument("--out", help="FILE.gif or FILE.mp4 (default RESULT_DIR/animation.gif); FILE.png with --at")
    ani.add_argument("--at", type=float, metavar="T", help="write a PNG still of time T [s] instead")
    ani.set_defaults(func=_animate)
    lst = sub.add_parser("list", help="presets, scenarios and controllers")
    lst.add_argument("--json", action="store_true")
    lst.set_defaults(func=_list)
    return p


def main(argv=None) -> int:
    """Entry point; returns the exit status (0 ok, 2 bad input, 3 diverged run, 1 other error)."""
    args = parser().parse_args(argv)
    try:
        return args.func(args)
    except FlexbaseError as exc:
        print(f"flexbase: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("flexbase: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # one line, no traceback, unless asked for
        if os.environ.get("FLEXBASE_DEBUG"):
            raise
        print(f"flexbase: internal error: {type(exc).__name__}: {exc} (set FLEXBASE_DEBUG=1 for the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
