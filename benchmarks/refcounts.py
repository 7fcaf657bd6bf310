"""How many reference-count operations numba's compiled code makes per call of each part of a control step.

    .venv/bin/python benchmarks/refcounts.py [SCENARIO ...]     # default: paper-slow xarm7-mount-line

numba counts the references of every array it holds: a call of ``NRT_incref`` / ``NRT_decref`` (a function call
and an atomic add each) wherever its pruning pass cannot prove a pair redundant.  This script counts those calls
for the parts that :mod:`bench_parts` times (same calls, same states) and for a whole closed-loop step, by adding a
counter to numba's runtime module before numba builds it (``numba.core.runtime.nrtdynmod``, numba's own code; the
patch is numba-version specific and only ever used here).  Counts, not times: they do not depend on the load.

What one costs: the last table times a function that allocates one array (which keeps numba from pruning the
reference counts of its arguments) called with a tuple of 2 or of 20 arrays, the difference per extra
incref/decref pair (best of 5 rounds; this one is a time and depends on the machine).
"""

from __future__ import annotations

import ctypes
import os
import sys
import time
from typing import NamedTuple

import numba.core.runtime.nrtdynmod as nrtdynmod
from llvmlite import ir

CALLS = (ctypes.c_int64 * 2)()  # NRT_incref calls, NRT_decref calls


def _counted(define, index: int):
    """``define(module, atomic)`` of NRT_incref (0) / NRT_decref (1), with a counter increment at its entry."""

    def counted(module, atomic):
        define(module, atomic)
        fn = module.get_global(("NRT_incref", "NRT_decref")[index])
        builder = ir.IRBuilder(fn.blocks[0])
        builder.position_at_start(fn.blocks[0])
        word = nrtdynmod._word_type
        ptr = builder.inttoptr(ir.Constant(word, ctypes.addressof(CALLS) + 8 * index), word.as_pointer())
        builder.store(builder.add(builder.load(ptr), ir.Constant(word, 1)), ptr)

    return counted


nrtdynmod._define_nrt_incref = _counted(nrtdynmod._define_nrt_incref, 0)
nrtdynmod._define_nrt_decref = _counted(nrtdynmod._define_nrt_decref, 1)

import bench_parts  # noqa: E402 (after the patch: numba builds its runtime on first compilation)
import numpy as np  # noqa: E402
from numba import njit  # noqa: E402

import flexbase  # noqa: E402

REPEATS = 1000


def _counts(rep, *args) -> float:
    """incref + decref calls per call of ``rep``'s function."""
    rep(1, *args)
    before = CALLS[0] + CALLS[1]
    rep(REPEATS, *args)
    return (CALLS[0] + CALLS[1] - before) / REPEATS


Arrays20 = NamedTuple("Arrays20", [(f"a{i}", np.ndarray) for i in range(20)])
Arrays2 = NamedTuple("Arrays2", [(f"a{i}", np.ndarray) for i in range(2)])


@njit(inline="always")
def _allocating(x, arrays):
    out = np.empty(3)
    for i in range(3):
        out[i] = arrays.a0[i] * x[i] + arrays.a1[i]
    return out


@njit
def _call_allocating(N, x, arrays):
    s = 0.0
    for _ in range(N):
        s += _allocating(x, arrays)[0]
    return s


def _pair_cost() -> tuple[float, float, float]:
    """Per call of :func:`_allocating` with 2 and 20 arrays, and per extra incref/decref pair [s]."""
    x = np.ones(3)
    times = []
    for arrays in (Arrays2(*[np.ones(3) for _ in range(2)]), Arrays20(*[np.ones(3) for _ in range(20)])):
        _call_allocating(1, x, arrays)
        best = np.inf
        for _ in range(5):
            start = time.perf_counter()
            _call_allocating(1_000_000, x, arrays)
            best = min(best, (time.perf_counter() - start) / 1_000_000)
        times.append(best)
    return times[0], times[1], (times[1] - times[0]) / 18


def main() -> None:
    names = sys.argv[1:] or ["paper-slow", "xarm7-mount-line"]
    bench_parts._per_call = _counts
    labels = ["model terms", "forward dynamics", "RK4 plant step", "pinv-vs resolve", "control step"]
    print("NRT_incref + NRT_decref calls per call")
    print("| scenario | " + " | ".join(labels) + " | whole loop, per control step |")
    print("|---" * (len(labels) + 2) + "|")
    for name in names:
        parts = bench_parts.parts(name)
        scenario = flexbase.load_scenario(name).replace(controller="pinv-vs")
        flexbase.simulate(scenario.replace(duration=0.01, settle=0.0))
        before = CALLS[0] + CALLS[1]
        result = flexbase.simulate(scenario)
        per_step = (CALLS[0] + CALLS[1] - before) / len(result.t)
        print(f"| {name} | " + " | ".join(f"{parts[label]:.0f}" for label in labels) + f" | {per_step:.0f} |")
    two, twenty, pair = _pair_cost()
    print(f"\nload average {os.getloadavg()[0]:.2f}; an allocating function called with a tuple of 2 arrays: "
          f"{two * 1e9:.0f} ns, of 20 arrays: {twenty * 1e9:.0f} ns; per extra incref/decref pair {pair * 1e9:.1f} ns")


if __name__ == "__main__":
    main()
