"""Benchmarks (``make bench`` = ``python -m benchmarks``), not tests.

Every benchmark compares against a baseline run in the same process and
prints the ratio.  ``benchmarks.targets`` measures the engine's four targets
and writes ``benchmarks/results.json``; ``python -m benchmarks`` exits 1 when
one of them is missed.  A benchmark is a module in this package with a ``NAME``
and a ``main()`` (keyword options it accepts are passed from the command
line); list it in :data:`MODULES` to have ``python -m benchmarks`` run it.

Every figure is timed by :func:`interleaved` (both sides the same number of
runs, A B A B ...) and judged on the median (:func:`figure`); the minimum and
maximum are recorded beside it, never used to judge.

Timings are for one core: the casadi evaluations use serial maps, and the BLAS
and OpenMP thread pools are limited to one thread before numpy is imported
(unless the environment already says otherwise).
"""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

#: Whether results are written to the tracked files (``benchmarks/results*.json``
#: and the README's table): only when asked (``python -m benchmarks --update``,
#: ``make bench-update``, or ``DOCKING_BENCH_UPDATE=1``).  Otherwise a run writes
#: them to ``benchmarks/out/`` (git-ignored) and the repository is untouched.
UPDATE = os.environ.get("DOCKING_BENCH_UPDATE") == "1"
OUT = Path(__file__).resolve().parent / "out"


def save_results(path: Path, results: dict) -> Path:
    """Write ``results`` as ``path`` (with :data:`UPDATE`, and the README's
    table from every results file) or as ``benchmarks/out/<name>``; returns
    where it went."""
    import json

    target = path if UPDATE else OUT / path.name
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(json.dumps(results, indent=2) + "\n")
    if UPDATE:
        from benchmarks.targets import write_readme

        write_readme()
    print(f"written {target}" + (" and the table of README.md" if UPDATE else ""))
    return target


#: Benchmark modules run by ``python -m benchmarks``, in order.
MODULES: tuple[str, ...] = (
    "benchmarks.targets",
    "benchmarks.contact",
    "benchmarks.accuracy_cost",
    "benchmarks.docking",
    "benchmarks.sweep",
    "benchmarks.cli",
    "benchmarks.sensitivity",
    "benchmarks.impact",
    "benchmarks.many",
    "benchmarks.compliant",
    "benchmarks.mechanism",
)


@dataclass(frozen=True)
class Side:
    """One side of a figure: what was timed and its run times [s], in run order."""

    label: str
    times: tuple[float, ...]

    @property
    def median(self) -> float:
        return statistics.median(self.times)

    def record(self) -> dict:
        """The side as ``results.json`` holds it (times in seconds)."""
        return {
            "label": self.label,
            "unit": "s",
            "median": self.median,
            "min": min(self.times),
            "max": max(self.times),
            "runs": len(self.times),
        }


def interleaved(
    fns: Sequence[Callable[[], object]],
    runs: int,
    clock: Callable[[], float] = time.perf_counter,
    warmup: bool = True,
) -> list[tuple[float, ...]]:
    """The times of ``runs`` calls of each of ``fns``, interleaved: round k calls
    every function once, in order (A B A B ...), so a slow spell of the shared
    machine falls on both sides alike and every side gets the same number of
    runs.  ``clock`` is the wall time (``time.process_time`` for CPU time);
    ``warmup`` calls each function once, untimed, first (maps, caches)."""
    if runs < 1:
        raise ValueError(f"runs must be at least 1, got {runs}")
    if warmup:
        for fn in fns:
            fn()
    times: list[list[float]] = [[] for _ in fns]
    for _ in range(runs):
        for fn, out in zip(fns, times, strict=True):
            t0 = clock()
            fn()
            out.append(clock() - t0)
    return [tuple(t) for t in times]


def sides(
    labelled: Sequence[tuple[str, Callable[[], object]]],
    runs: int,
    clock: Callable[[], float] = time.perf_counter,
    warmup: bool = True,
) -> list[Side]:
    """:func:`interleaved` of ``(label, function)`` pairs, as :class:`Side` s."""
    times = interleaved([fn for _, fn in labelled], runs, clock, warmup)
    return [Side(label, t) for (label, _), t in zip(labelled, times, strict=True)]


#: How a figure's value follows from the medians of its sides (``formula`` in
#: ``results.json``); ``scale`` converts seconds to the figure's unit.
FORMULAS: dict[str, Callable[[float, float | None, float], float]] = {
    "scale * measured": lambda m, b, k: k * m,
    "scale / measured": lambda m, b, k: k / m,
    "baseline / measured": lambda m, b, k: b / m,
    "measured / baseline": lambda m, b, k: m / b,
}


def value_of(formula: str, measured: float, baseline: float | None, scale: float = 1.0) -> float:
    """A figure's value from one time of each side [s] (see :data:`FORMULAS`)."""
    return FORMULAS[formula](measured, baseline, scale)


def is_met(value: float, target: float, better: str) -> bool:
    return bool(value >= target if better == "higher" else value <= target)


def figure(
    name: str,
    unit: str,
    target: float,
    better: str,
    formula: str,
    measured: Side,
    baseline: Side | None = None,
    scale: float = 1.0,
    **extra,
) -> dict:
    """One figure of a results file, judged on the median.

    ``value`` is the formula on the medians of both sides (a ratio is median
    over median); ``min`` and ``max`` are its range: over the run pairs (run k
    of one side against run k of the other, as interleaved) for a ratio, over
    the runs for an absolute figure.  ``met`` is ``value`` against ``target``,
    never another statistic."""
    if baseline is not None and len(baseline.times) != len(measured.times):
        raise ValueError(
            f"{name}: {len(measured.times)} measured runs, {len(baseline.times)} baseline"
        )
    if formula in ("baseline / measured", "measured / baseline"):
        if baseline is None:
            raise ValueError(f"{name}: a ratio needs a baseline")
        pairs = zip(measured.times, baseline.times, strict=True)
        spread = [value_of(formula, m, b) for m, b in pairs]
    else:
        spread = [value_of(formula, m, None, scale) for m in measured.times]
    value = value_of(formula, measured.median, baseline and baseline.median, scale)
    return {
        "name": name,
        "unit": unit,
        "target": target,
        "better": better,
        "statistic": "median",
        "formula": formula,
        "scale": scale,
        "value": value,
        "min": min(spread),
        "max": max(spread),
        "met": is_met(value, target, better),
        "measured": measured.record(),
        "baseline": None if baseline is None else baseline.record(),
        **extra,
    }


def loaded_library(prefix: str) -> bool | None:
    """Whether this process has loaded a compiled library whose file name starts
    with ``prefix`` (``contact_prescribed`` for its lane kernel): what ran, not
    what lies on disk (a library is found in whichever cache directory it was
    loaded from).  None where the process's memory map cannot be read (not
    Linux)."""
    try:
        maps = Path("/proc/self/maps").read_text()
    except OSError:
        return None
    for line in maps.splitlines():
        parts = line.split(maxsplit=5)
        name = Path(parts[5]).name if len(parts) == 6 else ""
        if name.startswith(prefix) and name.endswith(".so"):
            return True
    return False
