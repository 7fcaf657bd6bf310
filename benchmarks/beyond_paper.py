"""The issue-5 comparison beyond `flexbase reproduce`: the MuJoCo plant and a seeded robustness run.

Run: ``.venv/bin/python benchmarks/beyond_paper.py [--runs N]``; prints Markdown
recorded in benchmarks/BEYOND_RESULTS.md.

Robustness: :func:`flexbase.analysis.robustness.robustness` (what
``flexbase robustness SCENARIO --samples N --seed 0 --model-error 10
--base-acceleration measured --accel-noise 0.02`` runs): the controller's
model has every link mass, link inertia, the base mass, K_b and D_b scaled by
independent factors uniform in [0.9, 1.1] (the plant keeps the nominal
robot), and the base acceleration is the measured one (last sample) with
Gaussian noise of ACCEL_NOISE; every controller runs every draw.
"""

from __future__ import annotations

import argparse
import tempfile

import numpy as np

from flexbase.analysis.reproduce import table
from flexbase.analysis.robustness import robustness
from flexbase.loop.scenario import load_scenario
from flexbase.loop.simulate import simulate

CONTROLLERS = ("pinv-vs", "pinv-bvs", "pinv-bvs-sd", "pinv-bvs-sd-replan")
ACCEL_NOISE = 0.02  # m/s^2, about a tenth of the base acceleration's peak on paper-fast
MODEL_ERROR_PCT = 10.0
SEED = 0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=20)
    args = ap.parse_args()
    for name in ("paper-fast", "paper-slow"):
        base = load_scenario(name)
        print(f"## {name}: MuJoCo plant\n")
        print(table([simulate(base.replace(controller=c, plant="mujoco")).summary() for c in CONTROLLERS]) + "\n")
        print(f"## {name}: robustness, {args.runs} draws, seed {SEED} (+-{MODEL_ERROR_PCT:g} % model error, "
              f"measured base acceleration, noise {ACCEL_NOISE} m/s^2)\n")
        print(
            "| controller | completed | median peak [mm] | median residual [mm] | max path error [mm] | latest arrival "
            "[s] | draws where peak and residual both beat pinv-vs |"
        )
        print("|---|---|---|---|---|---|---|")
        with tempfile.TemporaryDirectory() as out:
            frame = robustness(
                base,
                out,
                controllers=CONTROLLERS,
                samples=args.runs,
                seed=SEED,
                model_error_pct=MODEL_ERROR_PCT,
                base_acceleration="measured",
                accel_noise=ACCEL_NOISE,
                progress=False,
                plots=False,
            )
        ref = frame[frame.controller == "pinv-vs"].set_index("sample")
        for c in CONTROLLERS:
            rows = frame[frame.controller == c].set_index("sample")
            wins = int(((rows.peak_base_deflection_m < ref.peak_base_deflection_m)
                        & (rows.residual_base_deflection_m < ref.residual_base_deflection_m)).sum())
            arrival = rows.path_end_time_s.astype(float).fillna(np.inf)
            print(
                f"| {c} | {int((rows.completed == True).sum())}/{len(rows)} | "  # noqa: E712 (NaN for errors)
                f"{rows.peak_base_deflection_m.median() * 1e3:.3f} | "
                f"{rows.residual_base_deflection_m.median() * 1e3:.4f} | "
                f"{rows.max_path_error_m.max() * 1e3:.2e} | {arrival.max():.3f} | {wins if c != 'pinv-vs' else '-'} |"
            )
        print()


if __name__ == "__main__":
    main()
