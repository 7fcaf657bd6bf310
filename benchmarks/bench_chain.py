"""Per-call time of the compiled chain dynamics against Pinocchio, on flex7 (k = 4, n = 7, nv = 11).

    PYTHONPATH=src NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/bench_chain.py [--robot PATH] [--repeats 400]

Both run in this process over the same 64 seeded random states (gravity on,
[0, 0, -9.81] m/s^2).  ``chain_forward`` and ``chain_terms`` are timed
inside a compiled loop (how the closed loop calls them: no Python per call)
and from Python; Pinocchio from Python (its only way in): ``pin.aba``
alone and the project's ``pinocchio_forward`` / ``pinocchio_terms``.  Each
row: best and median over the repeats of the mean per call in a short
window (500 compiled calls, 50 from Python: short enough that the best
window on a shared machine is rarely interrupted).  The last rows
add one ``terms`` and four ``forward`` calls: the dynamics of one closed-loop
control step with RK4 (issue 9 point 3 allows 20 us for the whole step).
First it prints the seconds of the first call of each function from Python:
the compilation with an empty numba cache (``FLEXBASE_CACHE_DIR=<empty
folder>``), the cache load otherwise.
"""

import argparse
import dataclasses
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
from numba import njit

from flexbase.dynamics.chain import chain_forward, chain_params, chain_terms
from flexbase.dynamics.pinocchio import build_pinocchio, pinocchio_forward, pinocchio_terms
from flexbase.robots.schema import load_robot_toml

FLEX7 = Path(__file__).resolve().parents[1] / "src/flexbase/data/robots/flex7.toml"


@njit
def _loop_forward(X, TAU, p, calls):
    s = 0.0
    out = np.empty(X.shape[1] // 2)
    for c in range(calls):
        i = c % X.shape[0]
        s += chain_forward(X[i], TAU[i], p, out)[0]
    return s


@njit
def _loop_terms(X, p, calls):
    s = 0.0
    for c in range(calls):
        s += chain_terms(X[c % X.shape[0]], p).M[0, 0]
    return s


def _per_call(run, calls: int, repeats: int) -> tuple[float, float]:
    """Best and median over ``repeats`` of the mean seconds per call of ``run(calls)``."""
    run(8)  # compile or warm up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run(calls)
        times.append((time.perf_counter() - start) / calls)
    return min(times), statistics.median(times)


def _python_loop(fn, states):
    def run(calls):
        for c in range(calls):
            fn(*states[c % len(states)])
    return run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", type=Path, default=FLEX7)
    ap.add_argument("--repeats", type=int, default=400)
    args = ap.parse_args()
    robot = dataclasses.replace(load_robot_toml(args.robot), gravity=np.array([0.0, 0.0, -9.81]))
    pm = build_pinocchio(robot)
    p = chain_params(pm)
    rng = np.random.default_rng(0)
    k, n, nv = robot.k, robot.n, robot.nv
    X = np.array([np.concatenate([rng.uniform(-0.05, 0.05, k), rng.uniform(-np.pi, np.pi, n),
                                  rng.uniform(-0.5, 0.5, k), rng.uniform(-2, 2, n)]) for _ in range(64)])
    TAU = rng.normal(scale=5.0, size=(64, n))
    F = np.array([np.concatenate([np.zeros(k), tau]) for tau in TAU])
    model, data = pm.model, pm.data
    for name, call in (
        ("chain_terms", lambda: chain_terms(X[0], p)),
        ("chain_forward", lambda: chain_forward(X[0], TAU[0], p, np.empty(X.shape[1] // 2))),
    ):
        start = time.perf_counter()
        call()
        print(f"{name} first call: {time.perf_counter() - start:.1f} s")
    fast, slow = 500, 50
    rows = [
        ("chain_forward", "compiled loop", _per_call(lambda c: _loop_forward(X, TAU, p, c), fast, args.repeats)),
        ("chain_terms", "compiled loop", _per_call(lambda c: _loop_terms(X, p, c), fast, args.repeats)),
        (
            "chain_forward",
            "from Python",
            _per_call(_python_loop(chain_forward, [(x, t, p) for x, t in zip(X, TAU)]), slow, args.repeats),
        ),
        ("chain_terms", "from Python", _per_call(_python_loop(chain_terms, [(x, p) for x in X]), slow, args.repeats)),
        (
            "pin.aba",
            "from Python",
            _per_call(
                _python_loop(lambda x, f: pin.aba(model, data, x[:nv], x[nv:], f), list(zip(X, F))), slow, args.repeats
            ),
        ),
        (
            "pinocchio_forward",
            "from Python",
            _per_call(_python_loop(pinocchio_forward, [(x, t, pm) for x, t in zip(X, TAU)]), slow, args.repeats),
        ),
        (
            "pinocchio_terms",
            "from Python",
            _per_call(_python_loop(pinocchio_terms, [(x, pm) for x in X]), slow, args.repeats),
        ),
    ]
    times = {(name, how): t for name, how, t in rows}
    for label, terms, forward in (
        ("chain_terms + 4 chain_forward", ("chain_terms", "compiled loop"), ("chain_forward", "compiled loop")),
        ("pinocchio_terms + 4 pin.aba", ("pinocchio_terms", "from Python"), ("pin.aba", "from Python")),
    ):
        rows.append((label, terms[1], tuple(a + 4 * b for a, b in zip(times[terms], times[forward]))))
    print(
        f"robot {args.robot.name}: k = {k}, n = {n}, nv = {nv}; machine {platform.machine()}, {os.cpu_count()} cores, "
        f"load average {os.getloadavg()[0]:.2f}; python {platform.python_version()}, pinocchio {pin.__version__}"
    )
    print("| function | called | best [us] | median [us] |")
    print("|---|---|---|---|")
    for name, how, (best, med) in rows:
        print(f"| {name} | {how} | {1e6 * best:.2f} | {1e6 * med:.2f} |")


if __name__ == "__main__":
    main()
