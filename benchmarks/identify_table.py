"""pinv-vs on paper-fast with a wrong, an identified and the true K_b as the controller's model (docs/identify.md).

Run: ``PYTHONPATH=src .venv/bin/python benchmarks/identify_table.py [--out DIR]``; prints the Markdown of
docs/identify.md.

1. Identification experiment: paper-fast with ``pinv`` (no vibration suppression) and the base released from
   xi = 10 mm, logged with seeded Gaussian noise (NOISE, per column) and fitted by ``flexbase identify`` (the CLI,
   ``--out DIR/identified.toml``).
2. Each model row is ``flexbase robustness paper-fast --identified MODEL.toml --model-error 0 --samples 1
   --controllers pinv-vs``: the controller computes with MODEL's K_b (the plant keeps the true robot).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from flexbase.analysis.robustness import robustness
from flexbase.loop.scenario import load_scenario
from flexbase.loop.simulate import simulate

NOISE = {"xi": 1e-5, "q": 1e-5, "dq": 1e-3, "tau": 1e-2}  # m, rad, rad/s, N m
SEED = 0


def identification_log(path: Path) -> None:
    """The identification experiment's log: measured columns of the run with seeded noise of NOISE."""
    result = simulate(load_scenario("paper-fast").replace(controller="pinv", xi0=[0.01]))
    rng = np.random.default_rng(SEED)
    cols = {"t": result.t}
    for name, values in result.columns().items():
        if name.split("_")[0] in NOISE:
            cols[name] = values + rng.normal(0.0, NOISE[name.split("_")[0]], values.shape)
    np.savetxt(
        path, np.column_stack(list(cols.values())), delimiter=",", header=",".join(cols), comments="", fmt="%.17g"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", help="folder for the log and the model files (default: a temporary one)")
    args = ap.parse_args()
    root = Path(args.out or tempfile.mkdtemp(prefix="identify-table-"))
    root.mkdir(parents=True, exist_ok=True)
    identification_log(root / "log.csv")
    cmd = [sys.executable, "-m", "flexbase.cli", "identify", str(root / "log.csv"), "--robot", "paper-3r", "--json",
           "--out", str(root / "identified.toml")]
    fit = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
    models = {}
    for label, factor in (("K_b -30 %", 0.7), ("K_b +30 %", 1.3)):
        path = root / f"K{factor:g}.toml"
        path.write_text(f'preset = "paper-3r"\n[[base]]\nstiffness = {500.0 * factor}\ndamping = 1.0\n')
        models[label] = path
    models["identified"] = root / "identified.toml"
    models["true (paper-3r)"] = None
    scenario = load_scenario("paper-fast")
    print(
        f"Identified from the log (noise std {NOISE}, seed {SEED}): K_b = {fit['stiffness'][0][0]:.2f} "
        f"+- {fit['stiffness_std'][0][0]:.2f} N/m, D_b = {fit['damping'][0][0]:.3f} +- {fit['damping_std'][0][0]:.3f} "
        f"N s/m (true: 500, 1.0); residual rms {fit['residual_rms']:.3g} N\n"
    )
    print(
        "| controller model | K_b [N/m] | peak base deflection [mm] | residual base deflection [mm] | max tip error "
        "[mm] | completed |"
    )
    print("|---|---|---|---|---|---|")
    from flexbase.robots.schema import load_robot

    for label, path in models.items():
        identified = load_robot(str(path)) if path else None
        with tempfile.TemporaryDirectory() as out:
            row = robustness(scenario, out, controllers=["pinv-vs"], samples=1, seed=SEED, model_error_pct=0.0,
                             workers=1, progress=False, plots=False, identified=identified).iloc[0]
        k_b = (identified or scenario.robot).K_b[0, 0]
        print(
            f"| {label} | {k_b:.2f} | {row.peak_base_deflection_m * 1e3:.3f} | "
            f"{row.residual_base_deflection_m * 1e3:.4f} | "
            f"{row.max_tip_error_m * 1e3:.3f} | {bool(row.completed)} |"
        )


if __name__ == "__main__":
    main()
