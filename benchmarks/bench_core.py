"""Speed of the closed loop and of flexbase.Controller against hand-written loops, recorded in benchmarks/RESULTS.md.

    make bench            # or: .venv/bin/python benchmarks/bench_core.py [--repeats 5]

Every flexbase case runs once first (loading, or on a new machine compiling,
the numba code), then ``--repeats`` times; the median is reported.  The
anchors (benchmarks/anchors.py: the same pinv-vs experiment written by hand
around Pinocchio and around MuJoCo) run in the same process, and the script
checks that they simulated the same thing (base deflection equal to
flexbase's).  Issue 9's targets: a 7-joint arm on a 3-axis mount <= 20 us per
control step and <= 0.15 x the Pinocchio anchor; paper-slow loop <= 0.07 s and
<= 0.05 x the MuJoCo anchor; ``flexbase run paper-slow --no-plots`` <= 0.8 s
once compiled; Controller.step <= 10 us (paper-3r) and <= 25 us (7-joint arm).  Issue 17's: Controller.step
with a target from outside, the recommended controller, <= 15 us (paper-3r) and <= 25 us (xArm 7)
(``--target-only``: those rows alone).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import flexbase
from flexbase.loop.simulate import simulate

sys.path.insert(0, str(Path(__file__).parent))
from anchors import mujoco_loop, pinocchio_loop  # noqa: E402

#: A 7-joint real arm (xArm 7) on its 4-axis mount, gravity on, with pinv-vs (which completes there): settle shortened.
ARM = ("xarm7-mount-line", {"settle": 1.0})
#: The recommended controller, and the cases of Controller.step with a target (issue 17: <= 15 / 25 us).
RECOMMENDED = "pinv-bvs-sd-zvd"
TARGET_CASES = (("paper-slow", {}, 15), ("xarm7-mount-line", {"settle": 1.0}, 25))


def _median_loop(scenario, repeats, compiled=True):
    simulate(scenario, compiled=compiled)
    runs = [simulate(scenario, compiled=compiled) for _ in range(repeats)]
    return statistics.median(r.wall_time_s for r in runs), runs[0]


def _controller_call(scenario, result, calls=5000, target=False) -> float:
    """Median over 5 rounds of the per-call time of Controller.step on the run's logged states [s].

    ``target``: a Controller built without a path, given the run's desired tip as ``target`` at every call
    (its velocity and acceleration by finite differences: the values do not change the time).
    """
    count = min(calls, len(result.t))
    rows = [(result.t[i], result.xi[i], result.q[i], result.vb[i], result.dq[i]) for i in range(count)]
    if target:
        ctrl = flexbase.Controller(scenario.robot, scenario.controller, q0=scenario.q0)
        p = np.ascontiguousarray(result.tip_des[:count])
        v = np.ascontiguousarray(np.gradient(p, result.t[:count], axis=0))
        a = np.ascontiguousarray(np.gradient(v, result.t[:count], axis=0))
        targets = [(p[i], v[i], a[i]) for i in range(count)]
    else:
        ctrl = flexbase.Controller.from_scenario(scenario)
        targets = [None] * count
    ctrl.step(*rows[0], target=targets[0])
    rounds = []
    for _ in range(5):
        ctrl.reset()
        start = time.perf_counter()
        for row, goal in zip(rows, targets):
            ctrl.step(*row, target=goal)
        rounds.append((time.perf_counter() - start) / len(rows))
    return statistics.median(rounds)


def _allocations(scenario, run, target: bool, calls=1000) -> str:
    """numba's heap allocations per call of Controller.step (its runtime's counters: only with NUMBA_NRT_STATS=1)."""
    from numba.core.runtime import rtsys

    ctrl = (flexbase.Controller(scenario.robot, scenario.controller, q0=scenario.q0) if target
            else flexbase.Controller.from_scenario(scenario))
    goal = (run.tip_des[0].copy(), np.zeros(run.info.m), np.zeros(run.info.m)) if target else None
    row = (run.xi[0], run.q[0], run.vb[0], run.dq[0])
    ctrl.step(0.0, *row, target=goal)
    before = rtsys.get_allocation_stats().alloc
    for i in range(calls):
        ctrl.step(i * scenario.dt, *row, target=goal)
    count = (rtsys.get_allocation_stats().alloc - before) / calls
    return f"{count:.0f}" if os.environ.get("NUMBA_NRT_STATS") == "1" else "n/a (NUMBA_NRT_STATS=1)"


def _target_rows(rows, scenarios) -> None:
    """Controller.step with a target from outside, the recommended controller, per robot (issue 17 item 2), next to
    the same with its path; and numba's heap allocations per call of each."""
    for name, changes, bound in scenarios:
        scenario = flexbase.load_scenario(name).replace(controller=RECOMMENDED, **changes)
        run = simulate(scenario)
        per_call = _controller_call(scenario, run, target=True)
        with_path = _controller_call(scenario, run)
        label = f"{RECOMMENDED}, {name} ({scenario.robot.n} joints)"
        rows.append((f"Controller.step with target, {label}", f"{per_call * 1e6:.2f} us",
                     f"the same with its path {with_path * 1e6:.2f} us", f"{per_call / with_path:.3f}",
                     f"<= {bound} us"))
        rows.append((f"allocations per Controller.step with target, {label}", _allocations(scenario, run, True),
                     f"with its path {_allocations(scenario, run, False)}", "", "0"))


def _process_time(repeats) -> float:
    """Median wall time of the whole ``flexbase run paper-slow --no-plots`` process [s] (compiled code cached)."""
    exe = Path(sys.executable).with_name("flexbase")
    times = []
    with tempfile.TemporaryDirectory() as out:
        for i in range(repeats + 1):
            start = time.perf_counter()
            subprocess.run([str(exe), "run", "paper-slow", "--no-plots", "--out", out], check=True, capture_output=True)
            if i:  # the first run may compile
                times.append(time.perf_counter() - start)
    return statistics.median(times)


class _Rows(list):
    """Table rows, printed as they come (a long benchmark shows its progress)."""

    def append(self, row):
        super().append(row)
        print("| " + " | ".join(row) + " |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--target-only", action="store_true", help="only the Controller.step rows with a target")
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; "
          f"python {platform.python_version()}")
    print("| case | flexbase (median) | anchor in the same process | ratio | target |")
    print("|---|---|---|---|---|")
    rows = _Rows()
    if args.target_only:
        _target_rows(rows, TARGET_CASES)
        return

    slow = flexbase.load_scenario("paper-slow")
    loop_s, run = _median_loop(slow, args.repeats)
    anchor_s, anchor_xi = mujoco_loop(slow, run.info.G_b)
    same = np.abs(anchor_xi - run.xi).max()
    rows.append(
        (
            "paper-slow pinv-vs loop",
            f"{loop_s:.4f} s",
            f"MuJoCo by hand {anchor_s:.3f} s (xi differs by {same:.1e} m)",
            f"{loop_s / anchor_s:.3f}",
            "<= 0.07 s and <= 0.05",
        )
    )
    per_call = _controller_call(slow, run)
    rows.append(("Controller.step, paper-3r", f"{per_call * 1e6:.2f} us", "", "", "<= 10 us"))

    name, changes = ARM
    arm = flexbase.load_scenario(name).replace(controller="pinv-vs", **changes)
    loop_s, run = _median_loop(arm, args.repeats)
    steps = len(run.t)
    anchor_s, anchor_xi = pinocchio_loop(arm, run.info.G_b)
    same = np.abs(anchor_xi - run.xi).max()
    label = f"{name} ({arm.robot.n} joints, k = {arm.robot.k}) per step"
    rows.append((label, f"{loop_s / steps * 1e6:.2f} us",
                 f"Pinocchio by hand {anchor_s / steps * 1e6:.1f} us (xi differs by {same:.1e})",
                 f"{loop_s / anchor_s:.3f}", "<= 20 us and <= 0.15"))
    per_call = _controller_call(arm, run)
    rows.append((f"Controller.step, {name}", f"{per_call * 1e6:.2f} us", "", "", "<= 25 us"))
    python_s, _ = _median_loop(arm, 1, compiled=False)
    rows.append(
        (f"{name} per step, compiled=False (Python around Pinocchio)", f"{python_s / steps * 1e6:.1f} us", "", "", "")
    )

    _target_rows(rows, TARGET_CASES)
    rows.append(
        ("`flexbase run paper-slow --no-plots` process", f"{_process_time(args.repeats):.3f} s", "", "", "<= 0.8 s")
    )


if __name__ == "__main__":
    main()
