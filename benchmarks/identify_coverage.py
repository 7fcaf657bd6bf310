"""How often the truth lies within 3 of ``flexbase identify``'s standard errors, over seeded draws (docs/identify.md).

Run: ``PYTHONPATH=src .venv/bin/python benchmarks/identify_coverage.py [--draws 30]`` (on an older checkout too: its
``src`` on PYTHONPATH).  The cases of ``tests/analysis/test_identify.py``'s honest-error test: 2.5 s runs of paper-3r,
the coupled planar 4R mount (full fits) and the diagonal planar 4R mount (diagonal fits), ``pinv``, each released from a
seeded random deflection; each log clean and with seeded Gaussian noise (NOISE, per column); the model given is 20 %
off.  Prints, per case, the share of draws with every fitted entry within 3 std and the largest |error| / std.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from flexbase.analysis.identify import identify, log_from_columns
from flexbase.loop.scenario import load_scenario
from flexbase.loop.simulate import simulate
from flexbase.robots.model import planar_4r_xy

NOISE = {"xi": 1e-5, "q": 1e-5, "dq": 1e-3, "tau": 1e-2}  # m, rad, rad/s, N m


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--draws", type=int, default=30)
    draws = ap.parse_args().draws
    coupled = replace(planar_4r_xy(), K_b=[[500.0, 150.0], [150.0, 800.0]], D_b=[[1.0, 0.2], [0.2, 1.5]])
    short = {"controller": "pinv", "duration": 2.0, "settle": 0.5}
    cases = {"paper-3r": load_scenario("paper-fast").replace(**short),
             "coupled": load_scenario("planar-4r-xy").replace(robot=coupled, **short),
             "diagonal": load_scenario("planar-4r-xy").replace(**short)}
    for case, base in cases.items():
        rng, k = np.random.default_rng(1000), base.robot.k
        z = {"clean": [], "noisy": []}
        for _ in range(draws):
            result = simulate(base.replace(xi0=list(rng.uniform(0.004, 0.012, k) * rng.choice([-1, 1], k))))
            robot = base.robot
            model = replace(robot, K_b=1.2 * robot.K_b, D_b=1.2 * robot.D_b)
            fitted = np.eye(k, dtype=bool) if case == "diagonal" else np.ones((k, k), bool)
            for label in z:
                cols = {c: v + (rng.normal(0.0, NOISE[c.split("_")[0]], v.shape) if label == "noisy" else 0.0)
                        for c, v in result.columns().items() if c.split("_")[0] in NOISE}
                r = identify(log_from_columns({"t": result.t, **cols}, model), model, diagonal=case == "diagonal")
                z[label].append(max(np.max(np.abs(est - truth)[fitted] / std[fitted]) for est, std, truth in
                                    ((r.stiffness, r.stiffness_std, robot.K_b), (r.damping, r.damping_std, robot.D_b))))
        for label, values in z.items():
            values = np.array(values)
            print(f"{case} {label}: {draws} draws, every entry within 3 std in {np.mean(values < 3):.0%}; "
                  f"max |error| / std: median {np.median(values):.3g}, largest {values.max():.3g}")


if __name__ == "__main__":
    main()
