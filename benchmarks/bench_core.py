"""Loop time of the closed-loop simulation (issue 2's speed target), recorded in benchmarks/RESULTS.md.

    make bench            # or: .venv/bin/python benchmarks/bench_core.py [--repeats 7]

For each case: the first call (which loads or compiles the numba code) and
then the median and best loop time (SimulationResult.wall_time_s: seconds in
the simulation loop) over the repeats.  Target: paper-slow with pinv-vs
(12 s simulated at 1 kHz) in at most 0.2 s of loop time.
"""

import argparse
import os
import platform
import statistics
import time

from flexbase.loop.scenario import load_scenario
from flexbase.loop.simulate import simulate

CASES = [
    ("paper-slow", "pinv-vs", "pinocchio", True),
    ("paper-slow", "pinv", "pinocchio", True),
    ("paper-slow", "extended-jacobian", "pinocchio", True),
    ("paper-fast", "pinv-vs", "pinocchio", True),
    ("paper-fast", "pinv-vs", "pinocchio", False),
    ("paper-fast", "pinv-vs", "mujoco", True),
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; "
          f"python {platform.python_version()}")
    print("| scenario | controller | plant | dynamics | steps | first call [s] | loop median [s] | loop best [s] | per step [us] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, controller, plant, compiled in CASES:
        scenario = load_scenario(name).replace(controller=controller, plant=plant)
        start = time.perf_counter()
        first = simulate(scenario, compiled=compiled)
        first_s = time.perf_counter() - start
        repeats = args.repeats if (compiled and plant == "pinocchio") else 2
        walls = [simulate(scenario, compiled=compiled).wall_time_s for _ in range(repeats)]
        steps = len(first.t)
        med = statistics.median(walls)
        kind = "compiled planar" if compiled and plant == "pinocchio" else ("Pinocchio (Python loop)" if plant == "pinocchio" else "compiled model, MuJoCo plant (Python loop)")
        print(f"| {name} | {controller} | {plant} | {kind} | {steps} | {first_s:.2f} | {med:.3f} | {min(walls):.3f} | {1e6 * med / steps:.1f} |")


if __name__ == "__main__":
    main()
