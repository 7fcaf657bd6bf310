"""Speed of the optimal-control reference and of the receding horizon (issue 20), recorded in benchmarks/RESULTS.md.

    .venv/bin/python benchmarks/bench_optimal.py [--scenarios NAME ...] [--no-refine] [--no-mpc]

Every run is flexbase's own loop with the controllers ``optimal`` and ``mpc`` (their default gains but for the
options below), pinocchio plant unless ``--plants`` says otherwise.

1. ``optimal`` on every shipped scenario (or those named): summary.json's ``ocp`` (nodes, iterations, whether the
   solve converged, its wall time and cost) and the closed-loop run's peak and residual vibration
   (``*_base_vibration_m``);
2. paper-slow's grid: ``optimal`` on its default grid and on one twice as fine, with the same iteration budget; the
   change of the two runs' cost (the problem's cost function on the control step's grid, the same for both), of
   their peak and residual (the finer grid is the larger problem: with an equal budget it may be less converged);
3. ``mpc`` on paper-3r (paper-fast) and a 7-joint arm (xarm7-mount-line) (or ``--mpc-scenarios`` on ``--plants``),
   horizon 0.3 s re-solved at 100 Hz: whether the run completes, the median and max wall time per solve against
   the 10 ms period (real time on one core: the median below it).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

import flexbase
from flexbase.loop.scenario import builtin_scenarios
from flexbase.loop.setup import run_context
from flexbase.optimal.law import weights
from flexbase.optimal.solve import Setup, run_cost

#: ``optimal``'s default settle weight, its default grid [s].
SETTLE, OCP_DT = 100.0, 0.01


def optimal_run(name: str, **gains):
    """``optimal`` on the shipped scenario ``name`` with ``gains`` (the rest default): the result."""
    scenario = flexbase.load_scenario(name)
    return flexbase.simulate(scenario.replace(controller="optimal", controller_gains=gains))


def optimal_row(name: str, settle: float = SETTLE) -> str:
    result = optimal_run(name, settle_weight=settle)
    s = result.summary()
    o = s["ocp"]
    return (f"| {name} | {o['nodes']} | {o['iterations']} | {o['converged']} | {o['solve_time_s']:.1f} "
            f"| {o['cost']:.4g} | {s['completed']} | {1e3 * s['peak_base_vibration_m']:.3g} "
            f"| {1e3 * s['residual_base_vibration_m']:.3g} |")


def refine_rows(max_iterations: int) -> list[str]:
    """paper-slow with ``optimal`` on its default grid and one twice as fine, the same budget."""
    scenario = flexbase.load_scenario("paper-slow")
    setup = Setup.from_run(run_context(scenario))
    rows = []
    for dt in (OCP_DT, OCP_DT / 2):
        result = optimal_run("paper-slow", ocp_dt=dt, max_iterations=float(max_iterations))
        s = result.summary()
        x = np.hstack([result.xi, result.q, result.vb, result.dq])
        cost = run_cost(setup, scenario.dt, weights(result.info.gains, scenario.dt), x, result.tau)
        rows.append((f"{dt * 1e3:g} ms", s["ocp"]["nodes"], s["ocp"]["iterations"], s["ocp"]["cost"], cost,
                     s["peak_base_vibration_m"], s["residual_base_vibration_m"]))
    lines = [f"| {r[0]} | {r[1]} | {r[2]} | {r[3]:.5g} | {r[4]:.5g} | {1e3 * r[5]:.4g} | {1e3 * r[6]:.4g} |"
             for r in rows]
    (_, _, _, _, c0, p0, r0), (_, _, _, _, c1, p1, r1) = rows
    lines.append(f"| change | | | | {100 * (c1 - c0) / c0:+.2f} % | {100 * (p1 - p0) / p0:+.2f} % | "
                 f"{100 * (r1 - r0) / r0:+.2f} % |")
    return lines


def mpc_row(name: str, plant: str = "pinocchio") -> str:
    scenario = flexbase.load_scenario(name).replace(controller="mpc", plant=plant)
    start = time.process_time()
    result = flexbase.simulate(scenario)
    cpu = time.process_time() - start
    s = result.summary()
    o = s["ocp"]
    period = 1.0 / o["rate_hz"]
    return (f"| {name} | {plant} | {s['completed']} | {o['solves']} | {1e3 * o['solve_time_median_s']:.2f} | "
            f"{1e3 * o['solve_time_max_s']:.1f} | {o['solve_time_median_s'] < period} | {o['failed_solves']} | "
            f"{cpu:.1f} | {1e3 * s['peak_base_vibration_m']:.3g} | {1e3 * s['residual_base_vibration_m']:.3g} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", nargs="*", default=sorted(builtin_scenarios()))
    parser.add_argument("--no-refine", action="store_true")
    parser.add_argument("--no-mpc", action="store_true")
    parser.add_argument("--mpc-scenarios", nargs="*", default=["paper-fast", "xarm7-mount-line"])
    parser.add_argument("--plants", nargs="*", default=["pinocchio"])
    parser.add_argument("--settle-weight", type=float, default=SETTLE, help=f"optimal's (default {SETTLE:g})")
    parser.add_argument("--refine-iterations", type=int, default=300, help="optimal's budget in the grid study")
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; "
          f"python {platform.python_version()}; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}", flush=True)
    print("\n| scenario | nodes | iterations | converged | solve [s] | cost [J s] | completed | peak [mm] "
          "| residual [mm] |\n|---|---|---|---|---|---|---|---|---|", flush=True)
    for name in args.scenarios:
        print(optimal_row(name, args.settle_weight), flush=True)
    if not args.no_refine:
        print("\n| paper-slow grid | nodes | iterations | cost on its grid [J s] | run's cost on 1 ms [J s] "
              "| peak [mm] | residual [mm] |\n|---|---|---|---|---|---|---|", flush=True)
        for line in refine_rows(args.refine_iterations):
            print(line, flush=True)
    if not args.no_mpc:
        print("\n| mpc | plant | completed | solves | median solve [ms] | max solve [ms] | median within the period "
              "| failed | CPU of the run [s] | peak [mm] | residual [mm] |\n"
              "|---|---|---|---|---|---|---|---|---|---|---|", flush=True)
        for plant in args.plants:
            for name in args.mpc_scenarios:
                print(mpc_row(name, plant), flush=True)
    print(f"\nload average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
