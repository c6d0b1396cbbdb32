"""The four performance targets of the docking engine, each beside its baseline.

``python -m benchmarks targets`` (part of ``make bench``) measures, in one run
on this machine, and writes ``benchmarks/results.json`` (each figure, its
baseline and its target; ``met`` says whether the target holds):

1. ``contact()`` through the public API, both ``Vehicle``s built (validated)
   in the timing, N = 200,000 random 3-D cases, against the numpy batched
   12 x 12 assemble-and-solve of ``benchmarks.contact`` (the same baseline for
   every ratio), both models: target >= 30x.
2. ``simulate()`` warm, the 3-D docking of ``benchmarks.docking`` (two attitude
   controllers, 201 samples, rtol 1e-10), compiled engine: target <= 0.6 ms
   per docking; the ratio to the scipy two-body formulation of
   ``tests/independent.py`` at equal accuracy (the loosest scipy tolerance
   whose error against a tight reference is at most the engine's) is reported
   beside it.
3. ``docking sweep`` of 20,000 ``idss-3d`` dockings with three dispersions,
   ``--workers 2``, wall time of the command including start-up (compiled
   libraries and the bytecode cache warm, as installed; best of 5 runs):
   target >= 15,000 dockings/s; baseline: ``simulate()``
   of the nominal docking in this process (best single call).  The CPU time
   of the command and its workers is recorded beside the wall time.
4. Cold start of ``docking run paper-example-1`` with the compiled cache and
   the bytecode cache warm, as installed (process start to exit, best of 5):
   target <= 0.3 s; baseline ``python -c "import numpy, casadi"``.

Timings are best-of-k (min) to reject interference from other jobs on the
shared machine (under load a process is preempted every few milliseconds, so
means are several times the best).  A missed target is recorded as such; ``main`` returns the
figures and ``python -m benchmarks`` exits 1 when any target is missed.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

from benchmarks import best_time, figure

NAME = "targets"
RESULTS = Path(__file__).resolve().parent / "results.json"
ROOT = Path(__file__).resolve().parents[1]

DISPERSIONS = {
    "rendezvous.velocity": {"distribution": "normal", "sigma": [0.01, 0.005, 0.005]},
    "rendezvous.attitude": {"distribution": "rotation", "max_angle": 0.03},
    "main.mass": {"distribution": "uniform", "low": 58000, "high": 62000},
}


def _cpu_of(fn) -> float:
    """CPU time (user + system) of the child processes ``fn`` runs and waits for."""
    import resource

    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    fn()
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def bench_contact(n: int, repeat: int) -> list[dict]:
    from benchmarks.contact import assemble, numpy_solve, public_contact, random_cases
    from docking.engine import api as engine

    d = random_cases(n)
    out = []
    for model in ("prescribed", "torque-free"):

        def api(model=model):
            return public_contact(d, model)

        res = api()  # compiles the closed-form block once (disk-cached), outside the timing
        A, b = assemble(d, model)
        x = numpy_solve(A, b)
        got = np.concatenate([res.V0, res.v0, res.Omega0, res.omega0], axis=1)
        agree = float(np.max(np.abs(got - x) / np.max(np.abs(x), axis=1, keepdims=True)))
        # best of k on both sides: a 15 ms call under load is often disturbed, so
        # it gets more tries; the 0.6 s baseline at least three (a disturbed
        # baseline would flatter the ratio)
        t_np = best_time(lambda model=model: numpy_solve(*assemble(d, model)), max(3, repeat // 2))
        t_api = best_time(api, 4 * repeat)
        out.append(
            figure(
                f"contact() {model}, N = {n}, incl. Vehicle validation: x numpy",
                t_np / t_api,
                "x",
                30.0,
                "higher",
                "numpy batched 12x12 assemble + np.linalg.solve [cases/s]",
                n / t_np,
                rate=n / t_api,
                agreement=agree,
                compiled_block=engine.CLOSED_FORM_BLOCK,
            )
        )
    return out


def bench_simulate(repeat: int) -> dict:
    from benchmarks.docking import SCIPY_LADDER, omega_impulse_error, scenario_dict
    from docking.engine import api as engine
    from docking.io.scenario import Scenario
    from docking.phases.simulate import simulate
    from tests import independent as ind

    d = scenario_dict()
    sc = Scenario.from_dict(d)
    st = engine.structure(sc)
    compiled = engine.is_compiled(st, True)  # compile once (disk cache), outside the timing
    res = simulate(sc)
    params = ind.from_scenario(d)
    samples = d["maneuver"]["samples"]
    ref = ind.simulate(params, samples=samples, rtol=1e-13, atol=1e-16)
    err = omega_impulse_error(res.maneuver.Omega, res.latch.impulse, ref)
    t = best_time(lambda: simulate(sc), 40 * repeat)
    chosen = None
    for rtol in SCIPY_LADDER:
        o = ind.simulate(params, samples=samples, rtol=rtol, atol=rtol * 1e-4)
        e = omega_impulse_error(o["Omega"], o["latch"]["impulse"], ref)
        if e <= err:
            chosen = (rtol, e)
            break
    if chosen is None:
        chosen = (SCIPY_LADDER[-1], e)
    rtol_sp, err_sp = chosen
    t_sp = best_time(
        lambda: ind.simulate(params, samples=samples, rtol=rtol_sp, atol=rtol_sp * 1e-4),
        max(2, repeat // 2),
    )
    return figure(
        "simulate() warm, 3-D docking, 2 attitude controllers, 201 samples, rtol 1e-10",
        t * 1e3,
        "ms per docking",
        0.6,
        "lower",
        f"scipy two-body formulation at equal accuracy (rtol {rtol_sp:.0e}) [ms per docking]",
        t_sp * 1e3,
        ratio_to_baseline=t_sp / t,
        error=err,
        baseline_error=err_sp,
        compiled=compiled,
    )


def bench_sweep(n: int) -> dict:
    import tomli_w

    from docking.engine import api as engine
    from docking.io.scenario import Scenario, builtin_dict
    from docking.phases.simulate import simulate
    from docking.studies import sweep as sw

    d = builtin_dict("idss-3d")
    spec = sw.load_spec({**d, "dispersions": DISPERSIONS}, seed=1)  # compiles once, cached
    sw.run_chunk(spec, 0, 4)
    sc = Scenario.from_dict(d)
    engine.is_compiled(engine.structure(sc), True)
    t_loop = best_time(lambda: simulate(sc), 200)  # best single docking, as for simulate()
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "sweep.toml"
        p.write_text(tomli_w.dumps({**d, "dispersions": DISPERSIONS}))
        out = ["--workers", "2", "--out", str(Path(tmp) / "r.parquet")]
        # As installed: the bytecode cache is written (a development shell's
        # PYTHONDONTWRITEBYTECODE would make every start compile the package's
        # sources, which an installed package never does); the warm-up writes it.
        env = {k: val for k, val in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}

        def run(samples=n):
            cmd = [sys.executable, "-m", "docking", "sweep", str(p), "--samples", str(samples)]
            subprocess.run([*cmd, *out], check=True, stdout=subprocess.DEVNULL, cwd=ROOT, env=env)

        run(200)
        wall = best_time(run, 5)
        cpu = _cpu_of(run)
    return figure(
        f"docking sweep idss-3d, {n} dockings, 3 dispersions, --workers 2, wall incl. start-up",
        n / wall,
        "dockings/s",
        15000.0,
        "higher",
        "serial simulate() in one process, best single docking [dockings/s]",
        1.0 / t_loop,
        wall_s=wall,
        cpu_s=cpu,
        dockings_per_cpu_s=n / cpu,
        note="on a loaded machine the wall time includes waiting for the CPU; cpu_s is the "
        "CPU time of the command and its workers",
    )


def bench_cold_start(repeat: int) -> dict:
    from docking.engine import api as engine
    from docking.io.scenario import builtin

    engine.is_compiled(engine.structure(builtin("paper-example-1")), True)

    # As installed: the bytecode cache is written (a development shell's
    # PYTHONDONTWRITEBYTECODE would make every start compile the package's
    # sources, which an installed package never does); the warm-up writes it.
    env = {k: val for k, val in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}

    def run(args):
        subprocess.run(
            [sys.executable, *args], check=True, stdout=subprocess.DEVNULL, cwd=ROOT, env=env
        )

    run(["-m", "docking", "run", "paper-example-1"])
    base = best_time(lambda: run(["-c", "import numpy, casadi"]), repeat)
    cold = best_time(lambda: run(["-m", "docking", "run", "paper-example-1"]), repeat)
    cpu = min(_cpu_of(lambda: run(["-m", "docking", "run", "paper-example-1"])) for _ in range(3))
    return figure(
        "cold start of docking run paper-example-1, compiled cache warm",
        cold,
        "s",
        0.3,
        "lower",
        'python -c "import numpy, casadi" [s]',
        base,
        cpu_s=cpu,
    )


def measure(cases: int = 200_000, repeat: int = 5, sweep_cases: int = 20_000) -> dict:
    figures = [*bench_contact(cases, repeat), bench_simulate(repeat), bench_sweep(sweep_cases)]
    figures.append(bench_cold_start(repeat))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    return {
        "machine": {
            "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(),
            "load_average_1min_at_end": load,
            "python": platform.python_version(),
            "casadi": ca.__version__,
            "numpy": np.__version__,
        },
        "figures": figures,
    }


def table(results: dict | list[dict]) -> str:
    """The README's performance table (Markdown) from one or more results dicts
    (``results.json``, ``results-sensitivity.json``): every figure, then the
    machine of each result file."""
    sets = [results] if isinstance(results, dict) else list(results)
    rows = [
        "| target | measured | baseline (same run) | met? |",
        "|---|---|---|---|",
    ]
    for res in sets:
        for f in res["figures"]:
            sign = ">=" if f["better"] == "higher" else "<="
            base = f"{f['baseline']}: {f['baseline_value']:.4g}"
            if "ratio_to_baseline" in f:
                base += f" ({f['ratio_to_baseline']:.0f}x slower than the engine)"
            if "jacobian_ms" in f:
                base += f"; the Jacobian took {f['jacobian_ms']:.3g} ms"
            rows.append(
                f"| {f['name']} {sign} {f['target']:g} {f['unit']} | {f['value']:.4g} "
                f"{f['unit']} | {base} | {'yes' if f['met'] else '**no**'} |"
            )
    rows.append("")
    for res in sets:
        m = res["machine"]
        what = f"{res['source']}: m" if "source" in res else "M"
        rows.append(
            f"{what}easured on {m['processor']} ({m['cpus']} cores, shared; load average "
            f"{m['load_average_1min_at_end']:.1f} at the end), Python {m['python']}, casadi "
            f"{m['casadi']}, numpy {m['numpy']}."
        )
    return "\n".join(rows) + "\n"


#: The sensitivity benchmark's results (benchmarks.sensitivity), in the README table too.
SENSITIVITY = Path(__file__).resolve().parent / "results-sensitivity.json"


def load_results(results: dict | None = None) -> list[dict]:
    """The result sets of the README table: ``results`` (default the file
    ``results.json``) and ``results-sensitivity.json`` when it exists, each
    with its ``source`` (file name)."""
    res = json.loads(RESULTS.read_text()) if results is None else results
    out = [dict(res, source=RESULTS.name)]
    if SENSITIVITY.exists():
        out.append(dict(json.loads(SENSITIVITY.read_text()), source=SENSITIVITY.name))
    return out


README = ROOT / "README.md"
MARKERS = ("<!-- benchmarks/results.json: begin -->", "<!-- benchmarks/results.json: end -->")


def readme_with_table(text: str, results: dict | list[dict]) -> str:
    """The README text with the generated table between its markers
    (``results`` as for :func:`table`)."""
    begin, end = MARKERS
    head, sep, rest = text.partition(begin)
    _, sep2, tail = rest.partition(end)
    if not sep or not sep2:
        raise ValueError(f"README.md has no {begin} ... {end} markers")
    return f"{head}{begin}\n{table(results)}{end}{tail}"


def main(cases: int | None = None, repeat: int | None = None) -> list[dict]:
    results = measure(cases or 200_000, repeat or 5)
    RESULTS.write_text(json.dumps(results, indent=2) + "\n")
    README.write_text(readme_with_table(README.read_text(), load_results(results)))
    print(table(results))
    print(f"written {RESULTS.relative_to(ROOT)} and the table of README.md")
    return results["figures"]


if __name__ == "__main__":
    figs = main()
    sys.exit(0 if all(f["met"] for f in figs) else 1)
