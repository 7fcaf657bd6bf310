"""Where a control step's time goes: each compiled part called in a compiled loop, per call.

    .venv/bin/python benchmarks/bench_parts.py [SCENARIO ...]     # default: paper-slow xarm7-mount-line

For each scenario (run with ``pinv-vs``) at its start state: the model terms, one forward-dynamics call, one
RK4 plant step, the controller's resolve and the whole control step, each called 20,000 times from a numba
loop (no Python between calls); the best of 7 rounds of process time per call [us].  Results are recorded in
RESULTS.md.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from numba import njit

import flexbase
from flexbase.controllers import get_controller
from flexbase.loop.setup import setup_run
from flexbase.plants import make_plant
from flexbase.structs import ControlInput

CALLS = 20_000


def _per_call(rep, *args) -> float:
    """Best of 7 rounds of ``rep(CALLS, *args)``, process time per call [s]."""
    rep(10, *args)
    best = np.inf
    for _ in range(7):
        start = time.process_time()
        rep(CALLS, *args)
        best = min(best, (time.process_time() - start) / CALLS)
    return best


def _looped(fn, arity: int):
    """A compiled loop calling ``fn`` with ``arity`` arguments N times (explicit arguments: the forward dynamics
    are inlined, which numba cannot do through ``*args``)."""
    if arity == 2:

        @njit(error_model="numpy")  # as flexbase compiles its per-step functions (_jit.jit)
        def rep(N, a, b):
            for _ in range(N):
                out = fn(a, b)
            return out

    elif arity == 3:

        @njit(error_model="numpy")  # as flexbase compiles its per-step functions (_jit.jit)
        def rep(N, a, b, c):
            for _ in range(N):
                out = fn(a, b, c)
            return out

    elif arity == 4:

        @njit(error_model="numpy")  # as flexbase compiles its per-step functions (_jit.jit)
        def rep(N, a, b, c, d):
            for _ in range(N):
                out = fn(a, b, c, d)
            return out

    else:

        @njit(error_model="numpy")  # as flexbase compiles its per-step functions (_jit.jit)
        def rep(N, a, b, c, d, e, f, g, h, i):
            for _ in range(N):
                out = fn(a, b, c, d, e, f, g, h, i)
            return out

    return rep


def parts(name: str) -> dict[str, float]:
    """Per-call times [s] of the parts of ``name``'s control step with pinv-vs, at its start state."""
    scenario = flexbase.load_scenario(name).replace(controller="pinv-vs")
    robot = scenario.robot
    k, n = robot.k, robot.n
    run = setup_run(scenario)
    model, step, ref_p, ctrl_p, cfg, x = run.model, run.step, run.ref_p, run.ctrl_p, run.cfg, run.x0
    plant = make_plant(scenario.plant, robot, scenario.dt, scenario.substeps)
    terms = model.terms(x, model.params)
    M, Jt = terms.M, terms.Jt
    inp = ControlInput(np.ascontiguousarray(Jt[:, k:]), np.ascontiguousarray(M[:k, k:]),
                       np.ascontiguousarray(M[k:, k:]), x[:k].copy(), x[k : k + n].copy(), np.zeros(k), np.zeros(n),
                       np.zeros(robot.m), np.zeros(n), cfg.tau_max, cfg.q_min, cfg.q_max, cfg.dq_max)
    z, zeros = np.array([0.0, 1.0]), np.zeros(k)
    tau = np.zeros(n)
    return {
        "model terms": _per_call(_looped(model.terms, 2), x, model.params),
        "forward dynamics": _per_call(_looped(model.forward, 4), x, tau, model.params, np.empty(k + n)),
        "RK4 plant step": _per_call(_looped(plant.step, 4), x, tau, scenario.dt, plant.params),
        "pinv-vs resolve": _per_call(_looped(get_controller("pinv-vs").resolve, 2), inp, ctrl_p),
        "control step": _per_call(_looped(step, 9), 0.5, x, z, zeros, zeros, cfg, model.params, ctrl_p, ref_p),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", default=["paper-slow", "xarm7-mount-line"])
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}; per call, best of 7 rounds of {CALLS} calls")
    print("| scenario | " + " | ".join(["model terms", "forward dynamics", "RK4 plant step", "pinv-vs resolve",
                                        "control step"]) + " |")
    print("|---|---|---|---|---|---|")
    for name in args.scenarios:
        times = parts(name)
        print(f"| {name} | " + " | ".join(f"{t * 1e6:.2f} us" for t in times.values()) + " |", flush=True)


if __name__ == "__main__":
    main()
