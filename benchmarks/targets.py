"""The four performance targets of the docking engine, each beside its baseline.

``python -m benchmarks targets`` (part of ``make bench``) measures, in one run
on this machine, and writes ``benchmarks/results.json`` (each figure, both of
its sides and its target; ``met`` says whether the target holds) and the
README's table; ``python -m benchmarks.targets --readme`` writes the table
from the results files on disk without measuring.

1. ``contact()`` through the public API, both ``Vehicle``s built (validated)
   in the timing, N = 200,000 random 3-D cases, against the numpy batched
   12 x 12 assemble-and-solve of ``benchmarks.contact`` (the same baseline for
   every ratio), both models: target >= 30x.
2. ``simulate()`` warm, the 3-D docking of ``benchmarks.docking`` (two attitude
   controllers, 201 samples, rtol 1e-10), compiled engine: target <= 0.6 ms
   per docking; the scipy two-body formulation of :mod:`independent` at equal
   accuracy (the loosest scipy tolerance whose error against a tight
   reference is at most the engine's) is run beside it, and its ratio
   recorded.
3. ``docking sweep`` of 20,000 ``idss-3d`` dockings with three dispersions,
   ``--workers 2``, wall time of the command including start-up (compiled
   libraries and the bytecode cache warm, as installed): target >= 15,000
   dockings/s; baseline: one ``simulate()`` of the nominal docking in this
   process.  The CPU time of the command and its workers is recorded beside
   the wall time.
4. Cold start of ``docking run paper-example-1`` with the compiled cache and
   the bytecode cache warm, as installed (process start to exit): target
   <= 0.3 s; baseline ``python -c "import numpy, casadi"``.

Both sides of a figure get the same number of runs, interleaved
(:func:`benchmarks.interleaved`), and every figure is judged on the median;
the minimum and maximum are recorded beside it.  A target missed on the
median is recorded as missed (``met: false``); ``main`` returns the figures
and ``python -m benchmarks`` exits 1 when any target is missed.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

from benchmarks import figure, loaded_library, save_results, sides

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


def bench_contact(n: int, runs: int) -> list[dict]:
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
        measured, baseline = sides(
            [
                (f"contact() {model}, both Vehicles built, {n} cases", api),
                (
                    f"numpy batched 12x12 assemble + np.linalg.solve, {n} cases",
                    lambda model=model: numpy_solve(*assemble(d, model)),
                ),
            ],
            runs,
        )
        out.append(
            figure(
                f"contact() {model}, N = {n}, incl. Vehicle validation: x numpy",
                "x",
                30.0,
                "higher",
                "baseline / measured",
                measured,
                baseline,
                rate=n / measured.median,
                baseline_rate=n / baseline.median,
                agreement=agree,
                compiled_block=engine.CLOSED_FORM_BLOCK,
                # the lane kernel's library loaded in this process: the compiled path ran
                compiled=loaded_library(f"contact_{model.replace('-', '_')}"),
            )
        )
    return out


def bench_simulate(runs: int) -> dict:
    import independent as ind
    from benchmarks.docking import SCIPY_LADDER, omega_impulse_error, scenario_dict
    from docking.engine import api as engine
    from docking.io.scenario import Scenario
    from docking.phases.simulate import simulate

    d = scenario_dict()
    sc = Scenario.from_dict(d)
    st = engine.structure(sc)
    compiled = engine.is_compiled(st, True)  # compile once (disk cache), outside the timing
    res = simulate(sc)
    params = ind.from_scenario(d)
    samples = d["maneuver"]["samples"]
    ref = ind.simulate(params, samples=samples, rtol=1e-13, atol=1e-16)
    err = omega_impulse_error(res.maneuver.Omega, res.latch.impulse, ref)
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
    measured, baseline = sides(
        [
            ("simulate(), compiled engine", lambda: simulate(sc)),
            (
                f"scipy two-body formulation at equal accuracy (rtol {rtol_sp:.0e})",
                lambda: ind.simulate(params, samples=samples, rtol=rtol_sp, atol=rtol_sp * 1e-4),
            ),
        ],
        runs,
    )
    return figure(
        "simulate() warm, 3-D docking, 2 attitude controllers, 201 samples, rtol 1e-10",
        "ms per docking",
        0.6,
        "lower",
        "scale * measured",
        measured,
        baseline,
        scale=1e3,
        ratio_to_baseline=baseline.median / measured.median,
        error=err,
        baseline_error=err_sp,
        compiled=compiled,
    )


def bench_sweep(n: int, runs: int) -> dict:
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
        measured, baseline = sides(
            [
                (f"docking sweep --samples {n} --workers 2, wall", run),
                (
                    "simulate() of the nominal docking in this process, one call",
                    lambda: simulate(sc),
                ),
            ],
            runs,
        )
        cpu = _cpu_of(run)
    return figure(
        f"docking sweep idss-3d, {n} dockings, 3 dispersions, --workers 2, wall incl. start-up",
        "dockings/s",
        15000.0,
        "higher",
        "scale / measured",
        measured,
        baseline,
        scale=float(n),
        baseline_rate=1.0 / baseline.median,
        cpu_s=cpu,
        dockings_per_cpu_s=n / cpu,
        note="on a loaded machine the wall time includes waiting for the CPU; cpu_s is the "
        "CPU time of one more run of the command and its workers",
    )


def bench_cold_start(runs: int) -> dict:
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

    command = ["-m", "docking", "run", "paper-example-1"]
    measured, baseline = sides(
        [
            ("docking run paper-example-1, process start to exit", lambda: run(command)),
            ('python -c "import numpy, casadi"', lambda: run(["-c", "import numpy, casadi"])),
        ],
        runs,
    )
    cpu = statistics.median(_cpu_of(lambda: run(command)) for _ in range(3))
    return figure(
        "cold start of docking run paper-example-1, compiled cache warm",
        "s",
        0.3,
        "lower",
        "scale * measured",
        measured,
        baseline,
        cpu_s_median_of_3=cpu,
    )


def measure(
    cases: int = 200_000, runs: int = 9, sweep_cases: int = 20_000, sweep_runs: int = 5
) -> dict:
    figures = [
        *bench_contact(cases, runs),
        bench_simulate(runs),
        bench_sweep(sweep_cases, sweep_runs),
        bench_cold_start(runs),
    ]
    return {"machine": machine(), "figures": figures}


def machine() -> dict:
    """The machine and the load it was under, as a results file records it."""
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    return {
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "load_average_1min_at_end": load,
        "python": platform.python_version(),
        "casadi": ca.__version__,
        "numpy": np.__version__,
    }


def _seconds(t: float) -> str:
    return f"{t * 1e3:.3g} ms" if t < 1 else f"{t:.3g} s"


def row(f: dict) -> str:
    """The table row of figure ``f``: figure | target | median | min-max |
    baseline median | met."""
    sign = ">=" if f["better"] == "higher" else "<="
    runs = f["measured"]["runs"]
    if f["baseline"] is None:
        base = f"none ({runs} runs)"
    else:
        base = f"{f['baseline']['label']}: {_seconds(f['baseline']['median'])} ({runs} runs each)"
    if "ratio_to_baseline" in f:
        base += f", {f['ratio_to_baseline']:.0f}x slower than the engine"
    if "jacobian_ms" in f:
        base += f"; the Jacobian took {f['jacobian_ms']:.3g} ms"
    return (
        f"| {f['name']} | {sign} {f['target']:g} {f['unit']} | {f['value']:.4g} {f['unit']} "
        f"| {f['min']:.4g}-{f['max']:.4g} | {base} | {'yes' if f['met'] else '**no**'} |"
    )


def table(results: dict | list[dict]) -> str:
    """The README's performance table (Markdown) from one or more results dicts
    (``results.json``, ``results-sensitivity.json``, ``results-impact.json``):
    every figure, then the machine of each result file."""
    sets = [results] if isinstance(results, dict) else list(results)
    rows = [
        "| figure | target | median | min-max | baseline median | met |",
        "|---|---|---|---|---|---|",
    ]
    for res in sets:
        rows += [row(f) for f in res["figures"]]
    rows.append("")
    rows.append(
        "Both sides of every figure are run the same number of times, interleaved; the "
        "figure is the median (a ratio is median over median) and is what is judged. "
        "min-max is the range over the run pairs (ratios) or the runs (absolute figures)."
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
#: The impact benchmark's results (benchmarks.impact), in the README table too.
IMPACT = Path(__file__).resolve().parent / "results-impact.json"
MANY = Path(__file__).resolve().parent / "results-many.json"
COMPLIANT = Path(__file__).resolve().parent / "results-compliant.json"
#: The impedance mechanism's results (benchmarks.mechanism: simulate() of
#: soft-capture >= 100x the independent scipy formulation), in the README table too.
MECHANISM = Path(__file__).resolve().parent / "results-mechanism.json"
#: The other modules' result files, in the order of the README table.
OTHER_RESULTS = (SENSITIVITY, IMPACT, MANY, COMPLIANT, MECHANISM)


def load_results(results: dict | None = None) -> list[dict]:
    """The result sets of the README table: ``results`` (default the file
    ``results.json``), then ``results-sensitivity.json`` and
    ``results-impact.json`` (:data:`OTHER_RESULTS`) where they exist, each
    with its ``source`` (file name)."""
    res = json.loads(RESULTS.read_text()) if results is None else results
    out = [dict(res, source=RESULTS.name)]
    for path in OTHER_RESULTS:
        if path.exists():
            out.append(dict(json.loads(path.read_text()), source=path.name))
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


def write_readme() -> None:
    """README.md's table from the results files on disk (no measuring)."""
    README.write_text(readme_with_table(README.read_text(), load_results()))


def main(cases: int | None = None, repeat: int | None = None) -> list[dict]:
    runs = repeat or 9
    results = measure(cases or 200_000, runs, sweep_runs=min(runs, 5))
    save_results(RESULTS, results)
    print(table(results))
    return results["figures"]


if __name__ == "__main__":
    if sys.argv[1:] == ["--readme"]:
        write_readme()
        sys.exit(0)
    figs = main()
    for f in figs:
        if not f["met"]:
            print(f"target missed on the median: {f['name']}", file=sys.stderr)
    sys.exit(0 if all(f["met"] for f in figs) else 1)
