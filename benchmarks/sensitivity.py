"""Sensitivity and LinCov targets (issue 13), each beside its baseline in the same run.

``python -m benchmarks sensitivity`` (part of ``make bench``) measures, on the
3-D docking of :mod:`benchmarks.docking` (``idss-3d`` with constant-rate
profiles, two attitude controllers, 201 samples, rtol 1e-10, a loaded latch):

1. a full Jacobian of 5 outputs (contact impulse and torque, latch impulse and
   torque, Ω_T) with respect to 9 inputs (both masses, m's velocity, rate and
   attitude, both contact points, T, the latching point: 21 columns, 15 rows)
   by :func:`docking.sensitivity` at its default sensitivity tolerance
   (``SENSITIVITY_RTOL``, 1e-7: the derivative columns; the values at the
   scenario's rtol 1e-10), warm (its compiled function built and loaded),
   against one warm ``simulate()`` of the same scenario object (compiled
   engine, 201 samples, rtol 1e-10): target <= 5x.  Both are whole public
   calls: the Jacobian's time includes validating the scenario, packing p,
   the input tangents (the rotation's logarithm), the compiled adjoint
   function (closed forms and their Jacobians, the nominal integration at
   rtol 1e-10 with its dense output on the adjoint's grid, the right-hand
   side's Jacobian on it, the adjoint equations backward with their error
   estimate, checked against the sensitivity tolerance) and the unpacking
   into ``sens[output][input]``; simulate()'s
   includes packing, the engine and the result objects.  The Jacobian's
   absolute time, the CPU-time ratio, the VM (no C compiler) time, the build
   and compile time and the library size of its compiled function, and the
   CPU time of the same Jacobian with the sensitivities at the scenario's
   own tolerance (``rtol=1e-10``) are recorded beside it;
2. :func:`docking.lincov` of every differentiable output under the
   dispersions of :mod:`benchmarks.targets` (m's velocity normal, m's attitude
   rotation, M's mass uniform: 7 columns), warm (its compiled function on
   disk), one whole call from the scenario dict (parsing the scenario and the
   dispersions, the Jacobian, the covariance), against a 10^4-sample Monte
   Carlo of the same scenario and dispersions (``docking.studies.sweep.sweep``,
   compiled engine, one process, warm; sampling, the engine on every sample
   and the summary): target >= 100x.

Writes ``benchmarks/results-sensitivity.json`` in the format of
``benchmarks/results.json`` (figure, both sides, target, met), and the README's
performance table (:func:`benchmarks.targets.readme_with_table`, both result
files), and prints the table.  Both sides of a figure get the same number of
runs, interleaved, and the figure is the ratio of their medians (wall time;
the CPU-time ratio, ``time.process_time``, beside it).
"""

from __future__ import annotations

import json
import time

import numpy as np

from benchmarks import figure, sides
from benchmarks.docking import scenario_dict
from benchmarks.targets import (
    DISPERSIONS,
    README,
    SENSITIVITY,
    load_results,
    machine,
    readme_with_table,
    table,
)

NAME = "sensitivity"
RESULTS = SENSITIVITY

OUTPUTS = ["contact.impulse", "contact.torque", "latch.impulse", "latch.torque", "maneuver.Omega_T"]
#: The compiled function the benchmark's Jacobian runs (its library is recorded).
LIBRARY = "docking_sensitivity_adjoint"
WRT = [
    "main.mass",
    "rendezvous.mass",
    "rendezvous.velocity",
    "rendezvous.angular_velocity",
    "rendezvous.attitude",
    "contact.main_point",
    "contact.rendezvous_point",
    "maneuver.duration",
    "latch.main_point",
]


def _library(name: str) -> tuple[str | None, int | None]:
    from docking.engine import compiled as cc

    libs = sorted(cc.cache_dir().glob(f"{name}-*.so"), key=lambda f: f.stat().st_mtime)
    return (libs[-1].name, libs[-1].stat().st_size) if libs else (None, None)


def measure(runs: int = 21, samples: int = 10_000, mc_runs: int = 5) -> dict:
    from docking.engine import api as engine
    from docking.io.scenario import Scenario
    from docking.phases.simulate import simulate
    from docking.studies import covariance as lc
    from docking.studies import sensitivities as sn
    from docking.studies import sweep as sw

    d = scenario_dict()
    sc = Scenario.from_dict(d)
    st = engine.structure(sc)
    engine.is_compiled(st, True)  # simulate() runs the compiled engine (built once, cached)
    simulate(sc)
    # the VM Jacobian first: its graph, and what the compiled build reuses
    t0 = time.perf_counter()
    sens = sn.sensitivity(sc, OUTPUTS, WRT, compiled=False)
    first_vm = time.perf_counter() - t0
    (vm,) = sides(
        [("sensitivity(), VM", lambda: sn.sensitivity(sc, OUTPUTS, WRT, compiled=False))],
        max(3, runs // 4),
    )
    before = _library(LIBRARY)[0]
    t0 = time.perf_counter()
    sn.sensitivity(sc, OUTPUTS, WRT, compiled=True)  # C generated, compiled (once), loaded
    build = time.perf_counter() - t0
    lib, lib_size = _library(LIBRARY)
    compiled_now = lib != before  # else build_and_compile_s is only loading the library
    columns = sum(int(np.prod(np.shape(sens.inputs[k]))) for k in WRT)
    rows = sum(int(np.prod(np.shape(sens.nominal[k]))) for k in OUTPUTS)
    pair = [
        ("sensitivity(), compiled", lambda: sn.sensitivity(sc, OUTPUTS, WRT)),
        ("simulate() warm, compiled engine, the same scenario", lambda: simulate(sc)),
    ]
    jac, sim = sides(pair, runs)
    jac_cpu, sim_cpu = sides(pair, runs, time.process_time)
    tight = sc.maneuver.rtol
    sn.sensitivity(sc, OUTPUTS, WRT, rtol=tight, compiled=True)
    (at_tight,) = sides(
        [
            (
                "sensitivity() at the scenario's rtol, CPU",
                lambda: sn.sensitivity(sc, OUTPUTS, WRT, rtol=tight),
            )
        ],
        max(3, runs // 4),
        time.process_time,
    )
    figs = [
        figure(
            f"sensitivity(): full Jacobian, 5 outputs x 9 inputs ({rows} x {columns}), "
            "3-D docking, 2 controllers, warm",
            "x simulate()",
            5.0,
            "lower",
            "measured / baseline",
            jac,
            sim,
            jacobian_ms=jac.median * 1e3,
            cpu_ratio=jac_cpu.median / sim_cpu.median,
            cpu={"measured": jac_cpu.record(), "baseline": sim_cpu.record()},
            jacobian_vm=vm.record(),
            first_call_vm_s=first_vm,
            build_and_compile_s=build,
            compiled_in_this_run=compiled_now,
            library=lib,
            library_bytes=lib_size,
            sensitivity_rtol=sn.sensitivity_rtol(sc),
            scenario_rtol=tight,
            jacobian_cpu_at_scenario_rtol=at_tight.record(),
            method="adjoint equations (one direction per entry of x(T) the outputs read: "
            "3) by the classical Runge-Kutta method backward on a fixed grid (96 "
            "intervals at rtol 1e-7), the right-hand side's Jacobian on the nominal "
            "state's dense output, Richardson error estimate checked against the "
            "sensitivity tolerance (else the forward variational equations); the "
            "values from the state at the scenario's rtol; closed forms differentiated "
            "in SX; no finite differences",
        )
    ]
    dd = dict(d, dispersions=DISPERSIONS)
    lc.lincov(dd, compiled=True)  # its compiled function: built once, on disk
    sw.sweep(dd, 256, workers=1)  # compile / load the libraries
    lin, mc = sides(
        [
            ("lincov() from the scenario dict", lambda: lc.lincov(dd)),
            (
                f"docking sweep of {samples} samples, compiled, 1 process",
                lambda: sw.sweep(dd, samples, workers=1),
            ),
        ],
        mc_runs,
        warmup=False,  # both are warm: the calls above built and loaded what they run
    )
    figs.append(
        figure(
            f"lincov() of every output vs a {samples}-sample Monte Carlo, same scenario "
            "and dispersions",
            "x",
            100.0,
            "higher",
            "baseline / measured",
            lin,
            mc,
            lincov_ms=lin.median * 1e3,
        )
    )
    return {"machine": machine(), "figures": figs}


_FIELDS = ("name", "value", "unit", "target", "better", "met", "measured", "baseline", "method")


def main(repeat: int | None = None) -> list[dict]:
    results = measure(repeat or 21, mc_runs=min(repeat or 5, 5))
    RESULTS.write_text(json.dumps(results, indent=2) + "\n")
    README.write_text(readme_with_table(README.read_text(), load_results()))
    print(table(results))
    for f in results["figures"]:
        extra = {k: v for k, v in f.items() if k not in _FIELDS}
        print(f"  {f['name']}: {extra}")
    print(f"written {RESULTS.name} and the table of README.md")
    return results["figures"]


if __name__ == "__main__":
    main()
