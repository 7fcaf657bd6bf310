"""pinv-vs's scale-free switch (issue 17 item 5): the paper's rule against the default vs_cutoff on every robot.

Run: ``.venv/bin/python benchmarks/vs_cutoff.py [--cutoffs 0.001,0.01,0.02,0.05,0.1]``; prints the Markdown
table of docs/beyond-the-paper.md "The scale-free switch": for each shipped scenario and the two arms of
examples/ (a UR5 and a Kinova j2s6s200 on 3-axis mounts, gravity on), pinv's peak and residual base vibration,
then pinv-vs's with the paper's rule (the scenario's ``b_b_threshold``, else the paper's 1e4) and with each
cutoff: whether it completed, its peak and residual vibration [mm], the share of samples with vibration
suppression on, the mean share of the base directions it met and the median |det J_vs|.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from flexbase.loop.scenario import load_scenario
from flexbase.loop.simulate import simulate

PAPER_THRESHOLD = 1.0e4  # the paper's, and flexbase's default before vs_cutoff
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCENARIOS = ("paper-slow", "paper-fast", "planar-4r-xy", "flex7-line", "panda-mount-line", "xarm7-mount-line",
             str(EXAMPLES / "ur5-mount-line.toml"), str(EXAMPLES / "kinova-mount-line.toml"))


def _row(label: str, result) -> str:
    s = result.summary()
    on = float(np.mean(result.vs_active > 0)) if len(result.t) else 0.0
    met = float(np.mean(result.b_b * result.det_jvs)) if len(result.t) else 0.0
    done = "yes" if s["completed"] else f"**{s['status']} at {s['t_end']:.2f} s**"
    peak, residual = 1e3 * s["peak_base_vibration_m"], 1e3 * s["residual_base_vibration_m"]
    det = float(np.median(np.abs(result.det_jvs))) if len(result.t) else float("nan")
    return f"| | {label} | {done} | {peak:.4g} | {residual:.4g} | {on:.2f} | {met:.2f} | {det:.2g} |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cutoffs", default="0.001,0.01,0.02,0.05,0.1")
    args = parser.parse_args()
    cutoffs = [float(c) for c in args.cutoffs.split(",")]
    print("| scenario | controller | completed | peak vibration [mm] | residual vibration [mm] | VS on "
          r"| directions met | median \|det J_vs\| |")
    print("|---|---|---|---|---|---|---|---|")
    for name in SCENARIOS:
        base = load_scenario(name)
        pinv = simulate(base.replace(controller="pinv")).summary()
        print(f"| {Path(name).stem} | pinv | yes | {1e3 * pinv['peak_base_vibration_m']:.4g} | "
              f"{1e3 * pinv['residual_base_vibration_m']:.4g} | 0 | 0 | |")
        threshold = PAPER_THRESHOLD if base.b_b_threshold is None else base.b_b_threshold
        paper = simulate(base.replace(controller="pinv-vs", b_b_threshold=threshold, vs_cutoff=0.0))
        print(_row(f"pinv-vs, b_b_threshold = {threshold:g}", paper))
        for c in cutoffs:
            run = simulate(base.replace(controller="pinv-vs", b_b_threshold=None, vs_cutoff=c))
            print(_row(f"pinv-vs, vs_cutoff = {c:g}", run), flush=True)


if __name__ == "__main__":
    main()
