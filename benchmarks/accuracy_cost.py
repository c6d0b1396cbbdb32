"""What the numerically stable arrangement costs (issue 9): batched contact,
the emitted (stable) functions against the paper's cofactor arrangement.

Both arrangements come from the same derivation: ``generated/`` holds the
stable one, and the paper's (``ClosedForm.blocks``: explicit cofactors,
inverses of I and i') is emitted again here, at bench time, by the same
CasADi printer (``derive`` needs sympy; deriving takes a few seconds and is
not timed).  The two are evaluated the way the public API does (16 cases per
VM call, unrolled, serial maps of the same number of blocks, zero-copy
buffers) on the same seeded cases as ``benchmarks.contact``, on one core.

Why the timing is built so: on a shared, loaded machine wall-clock times vary
more than the difference measured.  Each sample is the process CPU time
(``time.process_time``: time the scheduler gives to other processes is not
counted) of one pass over a batch small enough to stay short (8,192 cases, a
few ms); the two arrangements alternate pass by pass (a slow spell hits both),
both get ``repeat`` passes (:func:`benchmarks.interleaved`), and the figure is
the ratio of the median pass times; the range of the pass-by-pass ratios is
printed next to it.  Target: stable / paper <= 1.3, on the median.
"""

from __future__ import annotations

import dataclasses
import statistics
import time

import casadi as ca
import numpy as np

from benchmarks import interleaved
from benchmarks.contact import MODELS, buffered, random_cases
from docking.engine.batch import CHUNK, unrolled
from docking.engine.loader import load

NAME = "accuracy-cost"
TARGET = 1.3


def paper_arrangement(name: str) -> ca.Function:
    """The paper's (cofactor) arrangement of derivation ``name``, emitted now."""
    from derive.emit.casadi_printer import emit_function_source
    from derive.registry import derivations

    cf = derivations()[name]()
    paper = dataclasses.replace(cf, numeric_blocks=None, numeric_outputs=None)
    scope: dict = {}
    exec(compile(emit_function_source(paper), f"<paper {name}>", "exec"), scope)  # noqa: S102
    return scope["build"]()


def _timer(fn: ca.Function, d: dict[str, np.ndarray], n: int):
    names = [fn.name_in(k) for k in range(fn.n_in())]
    inputs = [np.ascontiguousarray(d[k].reshape(n, -1)) for k in names]
    outputs = [np.empty((n, fn.size1_out(k) * fn.size2_out(k))) for k in range(fn.n_out())]
    mapped = unrolled(fn).map(n // CHUNK, "serial")
    keep = buffered(mapped, inputs, outputs)
    return keep, outputs


def main(cases: int = 8192, repeat: int = 200) -> dict[str, float]:
    n = max(CHUNK, cases - cases % CHUNK)
    d = random_cases(n, seed=0)
    ratios: dict[str, float] = {}
    print(
        f"Stable vs paper arrangement, batched contact, {n} cases per pass, 16 per VM call, "
        f"one core, median CPU time of {repeat} interleaved passes each"
    )
    print(f"{'model':<12} {'instr. paper':>12} {'instr. stable':>13} "
          f"{'paper M/s':>10} {'stable M/s':>11} {'ratio':>6} {'min-max':>10}")  # fmt: skip
    for model, name in MODELS.items():
        stable, paper = load(name).function, paper_arrangement(name)
        (ks, out_s), (kp, out_p) = _timer(stable, d, n), _timer(paper, d, n)
        t_p, t_s = interleaved([kp[1], ks[1]], repeat, time.process_time)
        ratio = statistics.median(t_s) / statistics.median(t_p)
        pairs = [s / p for s, p in zip(t_s, t_p, strict=True) if p > 0]
        ratios[model] = ratio
        agree = max(
            float(np.max(np.abs(a - b) / (1 + np.abs(b))))
            for a, b in zip(out_s, out_p, strict=True)
        )
        print(
            f"{model:<12} {paper.n_instructions():>12} {stable.n_instructions():>13} "
            f"{n / statistics.median(t_p) / 1e6:>10.2f} {n / statistics.median(t_s) / 1e6:>11.2f} "
            f"{ratio:>6.2f} {f'{min(pairs):.2f}-{max(pairs):.2f}':>10s}"
            f"   (max rel. difference of outputs {agree:.1e})"
        )
    worst = max(ratios.values())
    print(
        f"worst ratio {worst:.2f} (target <= {TARGET}): {'met' if worst <= TARGET else 'NOT met'}"
    )
    return ratios


if __name__ == "__main__":
    main()
