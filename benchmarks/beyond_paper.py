"""The issue-5 comparison beyond `flexbase reproduce`: the MuJoCo plant and a seeded Monte Carlo.

Run: ``.venv/bin/python benchmarks/beyond_paper.py [--runs N]``; prints Markdown
recorded in benchmarks/BEYOND_RESULTS.md.

Monte Carlo: the controller's model has every link mass, link inertia, the
base mass, K_b and D_b scaled by independent factors uniform in [0.9, 1.1]
(the plant keeps the nominal robot), and the base acceleration is the
measured one (last sample) with Gaussian noise of ACCEL_NOISE.  Draw i uses
seed i for the model and for the noise.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from flexbase.reproduce import table
from flexbase.scenario import load_scenario
from flexbase.simulate import simulate

CONTROLLERS = ("pinv-vs", "pinv-bvs", "pinv-bvs-sd", "pinv-bvs-sd-replan")
ACCEL_NOISE = 0.02  # m/s^2, about a tenth of the base acceleration's peak on paper-fast
MODEL_ERROR = 0.10


def perturbed(robot, seed: int):
    """``robot`` with masses, inertias, K_b, D_b scaled by factors uniform in 1 +- MODEL_ERROR (seeded)."""
    rng = np.random.default_rng(seed)
    f = lambda shape=None: rng.uniform(1 - MODEL_ERROR, 1 + MODEL_ERROR, shape)  # noqa: E731
    ch = robot.planar
    n = len(ch.link_masses)
    chain = dataclasses.replace(ch, base_mass=ch.base_mass * f(), link_masses=ch.link_masses * f(n), link_inertia=ch.link_inertia * f(n))
    return dataclasses.replace(robot, planar=chain, K_b=robot.K_b * f(), D_b=robot.D_b * f())


KEYS = ("peak_base_deflection_m", "residual_base_deflection_m", "max_path_error_m", "path_end_time_s")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=20)
    args = ap.parse_args()
    for name in ("paper-fast", "paper-slow"):
        base = load_scenario(name)
        print(f"## {name}: MuJoCo plant\n")
        print(table([simulate(base.replace(controller=c, plant="mujoco")).summary() for c in CONTROLLERS]) + "\n")
        print(f"## {name}: Monte Carlo, {args.runs} draws (+-{MODEL_ERROR:.0%} model error, measured base acceleration, noise {ACCEL_NOISE} m/s^2)\n")
        print("| controller | completed | median peak [mm] | median residual [mm] | max path error [mm] | latest arrival [s] | draws where peak and residual both beat pinv-vs |")
        print("|---|---|---|---|---|---|---|")
        noisy = base.replace(base_acceleration="measured", accel_noise=ACCEL_NOISE)
        runs = {c: [simulate(noisy.replace(controller=c, seed=i), controller_robot=perturbed(base.robot, i)).summary() for i in range(args.runs)]
                for c in CONTROLLERS}
        ref = runs["pinv-vs"]
        for c, ss in runs.items():
            v = {k: np.array([s[k] if s[k] is not None else np.inf for s in ss]) for k in KEYS}
            wins = sum(a["peak_base_deflection_m"] < b["peak_base_deflection_m"] and a["residual_base_deflection_m"] < b["residual_base_deflection_m"]
                       for a, b in zip(ss, ref))
            print(f"| {c} | {sum(s['completed'] for s in ss)}/{len(ss)} | {np.median(v['peak_base_deflection_m']) * 1e3:.3f} | "
                  f"{np.median(v['residual_base_deflection_m']) * 1e3:.4f} | {v['max_path_error_m'].max() * 1e3:.2e} | "
                  f"{v['path_end_time_s'].max():.3f} | {wins if c != 'pinv-vs' else '-'} |")
        print()


if __name__ == "__main__":
    main()
