"""Benchmarks (``make bench`` = ``python -m benchmarks``), not tests.

Every benchmark compares against a baseline run in the same process and
prints the ratio.  ``benchmarks.targets`` measures the engine's four targets
and writes ``benchmarks/results.json``; ``python -m benchmarks`` exits 1 when
one of them is missed.  A benchmark is a module in this package with a ``NAME``
and a ``main()`` (keyword options it accepts are passed from the command
line); list it in :data:`MODULES` to have ``python -m benchmarks`` run it.

Timings are for one core: the casadi evaluations use serial maps, and the BLAS
and OpenMP thread pools are limited to one thread before numpy is imported
(unless the environment already says otherwise).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

#: Benchmark modules run by ``python -m benchmarks``, in order.
MODULES: tuple[str, ...] = (
    "benchmarks.targets",
    "benchmarks.contact",
    "benchmarks.accuracy_cost",
    "benchmarks.docking",
    "benchmarks.sweep",
    "benchmarks.cli",
    "benchmarks.sensitivity",
)


def best_time(
    fn: Callable[[], object], repeat: int, clock: Callable[[], float] = time.perf_counter
) -> float:
    """The fastest of ``repeat`` calls of ``fn`` [s] (the least disturbed by the
    machine), by ``clock`` (wall time; ``time.process_time`` for CPU time)."""
    best = float("inf")
    for _ in range(repeat):
        t0 = clock()
        fn()
        best = min(best, clock() - t0)
    return best


def figure(name, value, unit, target, better, baseline, baseline_value, **extra) -> dict:
    """One figure of a results file: value, target, whether it is met, and its baseline."""
    met = value >= target if better == "higher" else value <= target
    return {
        "name": name,
        "value": value,
        "unit": unit,
        "target": target,
        "better": better,
        "met": bool(met),
        "baseline": baseline,
        "baseline_value": baseline_value,
        **extra,
    }
