"""Sweep throughput: 1,000 cases with the default local executor (paper-3r, or a shipped sweep such as a 7-joint arm's).

Default: paper-slow's path (1 m in -x, T = 9 s, settle 3 s) from a 25 x 20 grid of start points
around the paper's start tip position (0.771, 0.312) m, with pinv-vs and pinv (both run the whole
12 s there; the total simulated time is printed to show it).  ``--sweep xarm7-mount-workspace``:
the shipped 3-D sweep of the xArm 7 on its 4-axis mount under gravity (10 x 10 x 5 start points,
xarm7-mount-line's 0.3 m path, T = 2 s, settle 2 s, pinv-vs and pinv: 1,000 cases); its start
configurations come from inverse kinematics when the file is loaded, so that load is timed too
(``load_s``; ``wall_s`` is the run).  The sweep runs into a fresh folder (nothing skipped), on all
cores, without map figures: the run's wall time covers planning, starting the worker processes
(which load the compiled loops from numba's disk cache), every case, storing every case and
assembling the table.  Before the clock starts, one short run per controller in this process
compiles the loops into that cache if it is cold.

    .venv/bin/python benchmarks/bench_sweep.py [--workers N] [--sweep NAME]

Target (issues 3 and 10): at most 120 s on this 2-core machine.  Record results in benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time

import pandas as pd

from flexbase.analysis.sweep import load_sweep, run_sweep, sweep_from_dict
from flexbase.loop.scenario import load_scenario
from flexbase.loop.simulate import simulate

SPEC = {
    "robot": "paper-3r",
    "controllers": ["pinv-vs", "pinv"],
    "settle": 3.0,
    "start": {"x": [0.70, 0.80, 25], "y": [0.27, 0.35, 20], "rule": "nearest", "q_ref": [0.0, 0.5, 0.5]},
    "path": {"directions": [[-1.0, 0.0]], "lengths": [1.0], "durations": [9.0]},
    "success": {"max_tip_error_m": 1e-3},
}

#: A shipped scenario of each robot a benchmarked sweep may run, for the untimed warm-up.
WARM_UP = {"paper-3r": "paper-slow", "xarm7-mount": "xarm7-mount-line"}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    p.add_argument("--sweep", help="a shipped sweep or sweep file (default: the paper-3r grid above)")
    args = p.parse_args()
    load_before = os.getloadavg()
    start = time.perf_counter()
    sweep = load_sweep(args.sweep) if args.sweep else sweep_from_dict(SPEC, "bench-sweep")
    load = time.perf_counter() - start
    # Not timed: compile the loops into numba's disk cache if this source tree has not yet (~20 s per
    # controller); the workers then load them from the cache, as after any first run.
    start = time.perf_counter()
    warm = load_scenario(WARM_UP[sweep.robot])
    for controller in sweep.controllers:
        simulate(warm.replace(controller=controller, duration=0.1, settle=0.0))
    warm_up = time.perf_counter() - start
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        summary = run_sweep(sweep, tmp, workers=args.workers, plots=False)
        wall = time.perf_counter() - start
        table = pd.read_parquet(os.path.join(tmp, "table.parquet"))
    print(json.dumps({
        "warm_up_s (not timed)": round(warm_up, 1),
        "sweep": sweep.name,
        "load_s": round(load, 1),
        "cases": summary["cases"],
        "workers": args.workers or os.cpu_count(),
        "wall_s": round(wall, 1),
        "cases_per_s": round(summary["cases"] / wall, 2),
        "simulated_s_total": round(float(table.t_end.sum()), 1),
        "completed": int(table.completed.sum()),
        "loop_s_total": round(float(table.wall_time_s.sum()), 1),
        "loop_s_per_case_median_min": [round(float(table.wall_time_s.median()), 3),
                                       round(float(table.wall_time_s.min()), 3)],
        "load_average_before": [round(v, 2) for v in load_before],
        "load_average_after": [round(v, 2) for v in os.getloadavg()],
    }, indent=2))


if __name__ == "__main__":
    main()
