"""The ``flexbase`` command: a thin layer over the library."""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import warnings

from .errors import FlexbaseError


def _warn(lines) -> None:
    for line in lines:
        print(f"flexbase: warning: {line}", file=sys.stderr)


def _default_out(*names) -> str:
    """The default output folder ``results/NAME-...`` of a command, its name made of ``names`` (a scenario's name may
    be anything a result folder's summary.json says: :func:`flexbase.results.store.safe_name`), checked."""
    from .results.store import check_out, safe_name

    return str(check_out(os.path.join("results", safe_name("-".join(names)))))


def _run(args) -> int:
    from .loop.scenario import load_scenario
    from .loop.simulate import print_progress, simulate
    from .results.io import locked, start_warnings, write_run

    scenario = load_scenario(args.scenario)
    changes = {k: v for k, v in (("controller", args.controller), ("plant", args.plant)) if v is not None}
    if args.duration is not None:
        changes["duration"] = args.duration
    if changes:
        scenario = scenario.replace(**changes)
    max_memory = args.max_memory
    scenario.check_memory(max_memory)
    out = args.out or _default_out(scenario.name, scenario.controller, scenario.plant)
    if scenario.robot.locked:
        print("locked joints [m or rad]: " + ", ".join(f"{j} = {v:g}" for j, v in scenario.robot.locked.items()))
    early = start_warnings(scenario)
    _warn(early)
    with locked(out):
        result = simulate(
            scenario, progress=print_progress(f"{scenario.name} {scenario.controller}"), max_memory=max_memory
        )
        summary = write_run(result, out, plots=not args.no_plots, scenario=scenario)
    _warn(summary["warnings"][len(early) :])
    print(
        json.dumps(
            {
                k: summary[k]
                for k in (
                    "status",
                    "t_end",
                    "peak_base_deflection_m",
                    "residual_base_deflection_m",
                    "peak_base_vibration_m",
                    "residual_base_vibration_m",
                    "max_tip_error_m",
                    "singularity_crossings_s",
                )
            }
        )
    )
    print(f"wrote {out}")
    if result.status == "interrupted":
        print(
            f"flexbase: interrupted after t = {summary['t_end']:g} s; the files hold what was simulated",
            file=sys.stderr,
        )
        return 130
    if not result.completed:
        print(f"flexbase: run {'stopped' if result.status == 'limit' else 'diverged'}: {result.message}",
              file=sys.stderr)
        return 3
    return 0


_UNITS = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}


def memory_option(text: str) -> float:
    """``--max-memory``: a size in bytes, with an optional K, M, G or T suffix (powers of 1024; ``B`` or ``iB`` may
    follow), e.g. ``4G``, at most the machine's physical RAM.

    Raises
    ------
    FlexbaseError
        For text that is not such a size, a size that is not > 0 or not finite, or more than the RAM.
    """
    match = re.fullmatch(r"\s*((?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?)\s*([KMGT]?)(?:i?B)?\s*", text,
                         re.IGNORECASE)
    size = float(match[1]) * _UNITS[match[2].upper()] if match else math.nan
    ram = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    if not 0 < size <= ram:
        raise FlexbaseError(
            f"--max-memory: cannot read {text!r} as a size" if not match else
            f"--max-memory: {text} is {'not > 0' if not size > 0 else 'more than the RAM of this machine'}"
            + f"; allowed: a number of bytes > 0 and at most the RAM ({ram / 2**30:.3g} GiB), with an optional K, M, G "
            "or T suffix (powers of 1024), e.g. 4G"
        )
    return size


def _animate(args) -> int:
    from .results.animate import animate, still

    if args.at is not None:
        out = still(args.result_dir, args.at, args.out or os.path.join(args.result_dir, f"still-{args.at:g}s.png"))
        print(f"wrote {out}")
    else:
        out, frames = animate(args.result_dir, args.out or os.path.join(args.result_dir, "animation.gif"))
        print(f"wrote {out} ({frames} frames)")
    return 0


def _view(args) -> int:
    from .results.view import write_view

    out, data = write_view(args.result_dir, args.out, args.exaggerate)
    print(
        f"wrote {out} ({len(data['t'])} frames, base deflection x {data['factor']:g}"
        + (f"; {len(data['unresolved'])} meshes not found, drawn as inertia boxes" if data["unresolved"] else "")
        + ")"
    )
    return 0


def _reproduce(args) -> int:
    from .analysis.reproduce import reproduce

    report = reproduce(args.out)
    print(f"wrote {report}")
    return 0


def _singularity_map(args) -> int:
    from .analysis.singularity_map import check_sampling, conditioning_statistics, singularity_map
    from .loop.scenario import load_scenario
    from .robots.schema import load_robot

    check_sampling(args.samples, args.workspace_samples, args.seed, args.b_b_threshold)  # planar 3R too: none ignored
    robot = load_robot(args.robot)
    if not (robot.planar is not None and robot.n == 3 and robot.k == 1):
        summary = conditioning_statistics(
            robot,
            args.out,
            samples=args.samples,
            seed=args.seed,
            b_b_threshold=args.b_b_threshold,
            scenario=load_scenario(args.scenario) if args.scenario else None,
            workspace=args.workspace_samples,
        )
        print(
            f"{summary['samples']} joint-space samples (uniform within the joint limits): "
            f"{100 * summary['share_in_switched_off_band']:.1f}% in the switched-off band; median |det J_vs| "
            f"{summary['abs_det_jvs_quantiles']['p50']:.3g}"
        )
        ws = summary["workspace"]
        print(
            f"{ws['samples']} workspace samples (tip points in the reach ball, IK nearest q_ref): {ws['reached']} "
            f"reached, {ws['outside']} outside"
            + (f"; {100 * ws['share_in_switched_off_band']:.1f}% of those reached in the switched-off band; median "
               f"|det J_vs| {ws['abs_det_jvs_quantiles']['p50']:.3g}" if ws["reached"] else "")
        )
        if "path" in summary:
            print(f"along {summary['path']['scenario']}: {100 * summary['path']['share_in_switched_off_band']:.1f}% "
                  "of the samples in the switched-off band")
        print(f"wrote {args.out}")
        return 0
    summary = singularity_map(
        robot,
        load_scenario(args.scenario or "paper-slow"),
        args.out,
        resolution=args.resolution,
        workspace_resolution=args.workspace_resolution,
    )
    crossings = ", ".join(f"{c['t_s']:.3f}" for c in summary["crossings"]) or "none"
    print(f"{summary['scenario']} ({summary['controller']}): det J_vs changes sign at t = {crossings} s")
    print(f"wrote {args.out}")
    return 0


def _sweep(args) -> int:
    from .analysis.execute import check_workers
    from .analysis.sweep import load_sweep, run_sweep

    check_workers(args.workers)
    sweep = load_sweep(args.sweep, progress=True)
    out = args.out or _default_out("sweep", sweep.name)
    summary = run_sweep(sweep, out, workers=args.workers, scheduler=args.scheduler, plots=not args.no_plots)
    print(
        f"{summary['cases']} cases ({summary['skipped_already_stored']} already stored, "
        f"{summary['rerun_stored_by_other_source']} stored by other flexbase code and run again, "
        f"{summary['rerun_unreadable']} stored files unreadable and run again, "
        f"{summary['run_by_another_process']} run by another process, {summary['errors']} errors)"
    )
    for s in summary["shares"]:
        print(
            f"  {s['controller']:<20} T = {s['duration_s']:g} s, d = {s['displacement_m']} m: succeeds on "
            f"{s['succeeded']}/{s['reachable_start_points']} reachable start points ({100 * s['share']:.1f}%); "
            f"{s['completed']} completed, of which above a bound: {s['completed_but_above']}"
        )
    print(f"wrote {out}")
    return 0


def _robustness(args) -> int:
    from .analysis.robustness import robustness
    from .loop.scenario import load_scenario
    from .robots.schema import load_robot

    scenario = load_scenario(args.scenario)
    identified = load_robot(args.identified) if args.identified else None
    out = args.out or _default_out("robustness", scenario.name)
    robustness(
        scenario,
        out,
        controllers=args.controllers,
        samples=args.samples,
        seed=args.seed,
        model_error_pct=args.model_error,
        control_rates=args.control_rates,
        accel_noise=args.accel_noise,
        velocity_noise=args.velocity_noise,
        base_acceleration=args.base_acceleration,
        torque_limit=args.torque_limit,
        workers=args.workers,
        scheduler=args.scheduler,
        plots=not args.no_plots,
        identified=identified,
    )
    print(f"wrote {out}")
    return 0


def _identify(args) -> int:
    from .analysis.identify import check_out, free_decay, identify, read_log, report, write_identified
    from .robots.schema import load_robot

    if args.out:
        check_out(args.out)
    robot = load_robot(args.robot)
    log = read_log(args.log, robot)
    if args.free_decay:
        if args.diagonal:
            raise FlexbaseError(
                "--diagonal: --free-decay fits each base direction alone (diagonal) already; give one of the two"
            )
        if args.platform:
            raise FlexbaseError("--platform: --free-decay takes the platform from the model; give one of the two")
        result = free_decay(log, robot)
    else:
        result = identify(log, robot, diagonal=args.diagonal, width_s=args.width, platform=args.platform)
    written = write_identified(robot, result, args.out) if args.out else None
    print(json.dumps(result.as_json(), allow_nan=False) if args.json else report(result, robot))
    if written and not args.json:
        print(f"wrote {written}")
    return 0


def _benchmark(args) -> int:
    from .analysis.benchmark import benchmark

    out = args.out or _default_out("benchmark")
    result = benchmark(
        args.scenarios,
        args.methods,
        out,
        workers=args.workers,
        scheduler=args.scheduler,
        plots=not args.no_plots,
        draws=args.draws,
    )
    print(f"{result['cases']} cases ({result['skipped_already_stored']} already stored): {result['errors']} failed "
          f"(an error, no result), {result['incomplete']} ran and did not complete (see benchmark.md)")
    for c in result["targets"]:
        print(
            f"  {result['recommended']} on {c['scenario']} ({c['plant']}): "
            f"{'meets the targets' if not c['misses'] else '; '.join(c['misses'])}"
        )
    print(f"wrote {out}")
    return 0


def catalogue() -> dict:
    """Presets, scenarios and controllers, as ``flexbase list --json`` prints them."""
    from .controllers import controllers
    from .files import shipped_files
    from .loop.scenario import builtin_scenarios, scenario_description
    from .robots.model import PRESETS

    return {
        "presets": [{"name": n, "description": d} for n, (_, d) in PRESETS.items()]
        + [{"name": n, "description": scenario_description(p)} for n, p in sorted(shipped_files("robots").items())],
        "scenarios": [
            {"name": n, "description": scenario_description(p)} for n, p in sorted(builtin_scenarios().items())
        ],
        "controllers": [
            {"name": n, "description": law.description, "recommended": law.recommended, "kind": law.kind,
             "tracks_exactly": law.tracks_exactly, "respects_limits": law.respects_limits,
             "gains": [{"name": g.name, "unit": g.unit, "description": g.description,
                        "default": g.default, "rule": g.rule} for g in law.gains]}
            for n, law in controllers().items()
        ],
    }


def _list(args) -> int:
    cat = catalogue()
    if args.json:
        print(json.dumps(cat, indent=2))
        return 0
    for group, items in cat.items():
        print(f"{group}:")
        for item in items:
            mark = " (recommended)" if item.get("recommended") else ""
            print(f"  {item['name']:<26} {item['description']}{mark}")
    return 0


def _add_executor_options(subparser: argparse.ArgumentParser) -> None:
    """``--workers`` and ``--scheduler``: where the cases of a sweep or study run."""
    subparser.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    subparser.add_argument(
        "--scheduler", metavar="ADDRESS", help="run on a dask.distributed scheduler, e.g. tcp://host:8786"
    )


def _text(text: str) -> str:
    """A string argument: not empty (an empty one would read as "not given", or as the current folder)."""
    if not text.strip():
        raise FlexbaseError("must not be empty")
    return text


def _folder(text: str) -> str:
    """``--out`` of a command that writes a folder (:func:`flexbase.results.store.check_out`)."""
    from .results.store import check_out

    return str(check_out(text, "folder"))


def _file(text: str) -> str:
    """``--out`` of a command that writes one file (its extension is checked by the command)."""
    from .results.store import check_out

    return str(check_out(text, "file"))


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error ``flexbase: error: ARGUMENT: what is wrong (see flexbase COMMAND --help)`` (the
    usage block stays in ``--help``), and a check of every value by its type: a FlexbaseError a type raises is the
    message, and a string argument without a type of its own must not be empty (:func:`_text`)."""

    def add_argument(self, *args, **kwargs):
        if kwargs.get("action", "store") == "store" and "type" not in kwargs and "choices" not in kwargs:
            kwargs["type"] = _text
        if kwargs.get("type") not in (None, int, float):
            kwargs["type"] = _type(kwargs["type"])
        return super().add_argument(*args, **kwargs)

    def error(self, message):
        name, colon, what = message.partition(": ") if message.startswith("argument ") else ("", "", message)
        name = name.removeprefix("argument ").split("/")[-1]
        line = what if not colon or what.startswith(f"{name}: ") else f"{name}: {what}"
        self.exit(2, f"flexbase: error: {line} (see {self.prog} --help)\n")


def _type(check):
    """An argparse type from ``check(text)``, which raises FlexbaseError: its message becomes argparse's."""

    def convert(text):
        try:
            return check(text)
        except FlexbaseError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    convert.__name__ = check.__name__
    return convert


def parser() -> argparse.ArgumentParser:
    """The argument parser of the ``flexbase`` command."""
    from .controllers import controllers
    from .plants import PLANTS

    names = list(controllers())

    p = _Parser(prog="flexbase", description="Redundant manipulators on flexible bases: dynamics, control, simulation.")
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="simulate one scenario in closed loop")
    run.add_argument(
        "scenario",
        help="scenario name (flexbase list), path to a scenario .toml, or a result folder (re-run its settings)",
    )
    run.add_argument("--controller", choices=names)
    run.add_argument("--plant", choices=list(PLANTS))
    run.add_argument("--duration", type=float, help="path duration T [s] (overrides the file)")
    run.add_argument("--out", type=_folder, help="output folder (default results/SCENARIO-CONTROLLER-PLANT)")
    run.add_argument("--no-plots", action="store_true", help="skip figure.png")
    run.add_argument(
        "--max-memory", metavar="BYTES", type=memory_option,
        help="memory budget of the run, e.g. 4G (default: 25%% of the RAM)",
    )
    run.set_defaults(func=_run)
    rep = sub.add_parser(
        "reproduce", help="the paper's simulations with pinv-vs, pinv and extended-jacobian, and report.md"
    )
    rep.add_argument("--out", type=_folder, default="results", help="output folder (default results)")
    rep.set_defaults(func=_reproduce)
    ani = sub.add_parser("animate", help="animate a run (arm, exaggerated base deflection, path, tip trace)")
    ani.add_argument("result_dir", metavar="RESULT_DIR", help="a folder written by flexbase run")
    ani.add_argument(
        "--out", type=_file, help="FILE.gif or FILE.mp4 (default RESULT_DIR/animation.gif); FILE.png with --at"
    )
    ani.add_argument("--at", type=float, metavar="T", help="write a PNG still of time T [s] instead")
    ani.set_defaults(func=_animate)
    viw = sub.add_parser("view", help="a self-contained HTML page replaying a run in 3-D (meshes, slider, play)")
    viw.add_argument("result_dir", metavar="RESULT_DIR", help="a folder written by flexbase run")
    viw.add_argument("--out", type=_file, help="FILE.html (default RESULT_DIR/view.html)")
    viw.add_argument("--exaggerate", type=float, metavar="F", help="base deflection drawn F times (default: visible)")
    viw.set_defaults(func=_view)
    smap = sub.add_parser(
        "singularity-map", help="det J_vs maps in joint space and over the workspace, with a run's path"
    )
    smap.add_argument(
        "robot",
        nargs="?",
        default="paper-3r",
        help="preset or robot TOML (default paper-3r); a planar 3R arm gets the exact maps, any other robot "
        "the sampled distribution of det J_vs",
    )
    smap.add_argument("--scenario", help="the run drawn over the maps (planar 3R default paper-slow; others: none)")
    smap.add_argument(
        "--samples", type=int, default=2000, help="joint-space samples for robots other than planar 3R (default 2000)"
    )
    smap.add_argument(
        "--workspace-samples", type=int, default=300,
        help="tip points drawn in the workspace and solved by IK, robots other than planar 3R (default 300)",
    )
    smap.add_argument("--seed", type=int, default=0, help="seed of the joint-space and workspace samples (default 0)")
    smap.add_argument(
        "--b-b-threshold",
        type=float,
        default=1.0e4,  # singularity_map.PAPER_THRESHOLD (not imported to build the parser)
        help="the paper's switching threshold for the band, where --scenario gives none (default 1e4)",
    )
    smap.add_argument("--out", type=_folder, default=os.path.join("results", "singularity-map"), help="output folder")
    smap.add_argument("--resolution", type=int, default=361, help="joint-space grid points per axis (default 361)")
    smap.add_argument(
        "--workspace-resolution", type=int, default=61, help="workspace grid points per axis (default 61)"
    )
    smap.set_defaults(func=_singularity_map)
    swp = sub.add_parser("sweep", help="closed-loop runs over start positions, paths and controllers (local or Dask)")
    swp.add_argument(
        "sweep", metavar="SPEC.toml", help="a sweep file, or a shipped one: paper-3r-workspace, xarm7-mount-workspace"
    )
    swp.add_argument(
        "--out", type=_folder, help="output folder (default results/sweep-NAME); finished cases there are skipped"
    )
    _add_executor_options(swp)
    swp.add_argument("--no-plots", action="store_true", help="skip the map figures")
    swp.set_defaults(func=_sweep)
    rob = sub.add_parser(
        "robustness", help="seeded Monte Carlo: model error, sensor noise, control rate, torque limits"
    )
    rob.add_argument("scenario", help="scenario name (flexbase list) or path to a scenario .toml")
    rob.add_argument(
        "--samples", type=int, default=20, help="Monte Carlo samples, each run with every controller (default 20)"
    )
    rob.add_argument("--seed", type=int, default=0, help="seed of every draw (default 0)")
    rob.add_argument(
        "--controllers", nargs="+", default=["pinv-vs", "pinv", "extended-jacobian"], choices=names
    )
    rob.add_argument(
        "--model-error",
        type=float,
        default=10.0,
        metavar="PCT",
        help="controller model masses, inertias, K_b, D_b off by up to +-PCT %% (default 10)",
    )
    rob.add_argument(
        "--control-rates",
        type=float,
        nargs="+",
        metavar="HZ",
        help="control rates drawn from (default: the scenario's)",
    )
    rob.add_argument(
        "--base-acceleration", choices=["model", "measured"], help="base acceleration source (default: the scenario's)"
    )
    rob.add_argument(
        "--accel-noise", type=float, default=0.0, help="std of the measured base acceleration's noise [m/s^2]"
    )
    rob.add_argument(
        "--velocity-noise", type=float, default=0.0, help="std of the measured base velocity's noise [m/s]"
    )
    rob.add_argument("--torque-limit", type=float, help="joint torque bound [N m] (default: the scenario's)")
    rob.add_argument(
        "--identified",
        metavar="ROBOT.toml",
        help="the controllers' model: this robot (e.g. what flexbase identify --out wrote), perturbed by --model-error",
    )
    rob.add_argument("--out", type=_folder, help="output folder (default results/robustness-SCENARIO)")
    _add_executor_options(rob)
    rob.add_argument("--no-plots", action="store_true", help="skip distributions.png")
    rob.set_defaults(func=_robustness)
    idf = sub.add_parser("identify", help="fit the mount's K_b and D_b to a measured log (the base rows of eq. (1))")
    idf.add_argument(
        "log", metavar="LOG.csv", help="CSV with t, xi_*, q_*, dq_* (vb_*, ab_*, tau_* optional; timeseries.csv names)"
    )
    idf.add_argument("--robot", required=True, help="the arm's model: preset or robot TOML (its K_b, D_b are not used)")
    idf.add_argument("--json", action="store_true", help="print one JSON object (SI units)")
    idf.add_argument("--out", type=_file, metavar="FILE.toml", help="write the robot TOML with the identified K_b, D_b")
    idf.add_argument("--diagonal", action="store_true", help="fit diagonal K_b, D_b only")
    idf.add_argument("--platform", action="store_true",
                     help="also fit the [mount] platform's mass and inertia that the base rows see")
    idf.add_argument(
        "--free-decay",
        action="store_true",
        help="the arm held still, base released: per-axis frequency and damping ratio",
    )
    idf.add_argument(
        "--width",
        type=float,
        metavar="S",
        help="standard deviation of the Gaussian smoothing kernel [s] (default 0.01; 0.005 with --platform)",
    )
    idf.set_defaults(func=_identify)
    ben = sub.add_parser(
        "benchmark", help="every method on every shipped scenario (or those named): benchmark.md and a figure"
    )
    ben.add_argument(
        "scenarios", nargs="*", metavar="SCENARIO", help="scenario names or .toml paths (default: every shipped one)"
    )
    ben.add_argument(
        "--methods",
        nargs="+",
        choices=names,
        help="controllers (default: all; pinv and pinv-vs always run)",
    )
    ben.add_argument(
        "--draws", type=int, help="robustness draws (+-10 %% model error) per method and scenario (default 5)"
    )
    ben.add_argument(
        "--out", type=_folder, help="output folder (default results/benchmark); finished cases there are skipped"
    )
    _add_executor_options(ben)
    ben.add_argument("--no-plots", action="store_true", help="skip benchmark.png")
    ben.set_defaults(func=_benchmark)
    lst = sub.add_parser("list", help="presets, scenarios and controllers")
    lst.add_argument("--json", action="store_true")
    lst.set_defaults(func=_list)
    return p


def main(argv=None) -> int:
    """Entry point; returns the exit status (0 ok, 2 bad input, 3 diverged run or one stopped at a joint limit, 130
    interrupted, 1 other error)."""
    with warnings.catch_warnings(record=True) as caught:  # numpy's RuntimeWarnings, shown after the command
        try:
            code = _command(argv)
        finally:
            shown = list(caught)
    for w in shown if code != 2 else ():  # a bad input is said in its one line alone
        sys.stderr.write(warnings.formatwarning(w.message, w.category, w.filename, w.lineno))
    return code


def _command(argv) -> int:
    """Read the command line ``argv`` and run the command it asks for; its exit status (:func:`main`)."""
    try:
        args = parser().parse_args(argv)  # the parser lists the controllers: loading them may fail (an entry point)
        return args.func(args)
    except SystemExit as exc:  # a bad argument, said in one line by argparse (exit 2), or --help (0)
        return int(exc.code or 0)
    except FlexbaseError as exc:
        print(f"flexbase: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("flexbase: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (`flexbase list | head`): not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error when Python flushes stdout
        return 0
    except Exception as exc:  # one line, no traceback, unless asked for
        if os.environ.get("FLEXBASE_DEBUG"):
            raise
        print(
            f"flexbase: internal error: {type(exc).__name__}: {exc} (set FLEXBASE_DEBUG=1 for the traceback)",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())
