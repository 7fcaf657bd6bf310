"""Speed of the compiled loop per path type against ``line``, recorded in benchmarks/RESULTS.md (issue 17 item 1).

    .venv/bin/python benchmarks/bench_paths.py [--repeats 5]

paper-slow (pinv-vs, 12 s simulated at 1 kHz) with its path replaced by each type over the same time: a line,
waypoints (4 points), a circle (a full turn), a trajectory file (the line's samples at 10 ms) and a hold.  Each
runs once first (compiling or loading the code), then ``--repeats`` times; the median ``wall_time_s`` per control
step is reported, and its ratio to the line's.  Every path is the same compiled reference (a piecewise
polynomial, :func:`flexbase.controllers.trajectory.path_reference`): the cost differs only by the search of the
piece (log of the pieces) and the pieces' count.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
from pathlib import Path

import numpy as np

import flexbase
from flexbase.loop.simulate import simulate


def _paths(folder: Path) -> dict:
    """The scenario changes of each path type, from paper-slow's start (tip ~(0.771, 0.312) m)."""
    t = np.linspace(0.0, 9.0, 901)
    s = np.clip(t / 9.0, 0.0, 1.0)
    x = 0.77133523 - (10 * s**3 - 15 * s**4 + 6 * s**5)
    rows = "".join(f"{a!r},{b!r},0.31212186\n" for a, b in zip(t.tolist(), x.tolist()))
    (folder / "line.csv").write_text("t,p_x,p_y\n" + rows)
    return {
        "line": {},
        "waypoints": {"path_type": "waypoints", "displacement": None,
                      "path_keys": {"points": [[0.5, 0.45], [0.2, 0.3], [0.0, 0.35], [-0.2, 0.3]],
                                    "times": [2.0, 4.5, 7.0, 9.0]}},
        "circle": {"path_type": "circle", "displacement": None,
                   "path_keys": {"center": [0.57133523, 0.31212186], "angle": 2 * np.pi}},
        "trajectory": {"path_type": "trajectory", "displacement": None,
                       "path_keys": {"file": str(folder / "line.csv")}},
        "hold": {"path_type": "hold", "displacement": None},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    print("| path type | per control step (median) | ratio to line |")
    print("|---|---|---|")
    base = flexbase.load_scenario("paper-slow")
    line = None
    with tempfile.TemporaryDirectory() as folder:
        for name, changes in _paths(Path(folder)).items():
            scenario = base.replace(**changes)
            if name == "trajectory":
                scenario = scenario.replace(settle=base.t_total - scenario.duration)
            simulate(scenario)
            runs = [simulate(scenario) for _ in range(args.repeats)]
            assert all(r.completed for r in runs), name
            per_step = statistics.median(r.wall_time_s for r in runs) / len(runs[0].t)
            line = line or per_step
            print(f"| {name} | {per_step * 1e6:.2f} us | {per_step / line:.2f} |", flush=True)


if __name__ == "__main__":
    main()
