"""Sensitivity and LinCov targets (issue 13), each beside its baseline in the same run.

``python -m benchmarks sensitivity`` (part of ``make bench``) measures, on the
3-D docking of :mod:`benchmarks.docking` (``idss-3d`` with constant-rate
profiles, two attitude controllers, 201 samples, rtol 1e-10, a loaded latch):

1. a full Jacobian of 5 outputs (contact impulse and torque, latch impulse and
   torque, Ω_T) with respect to 9 inputs (both masses, m's velocity, rate and
   attitude, both contact points, T, the latching point: 23 columns) by
   :func:`docking.sensitivity`, warm (its function built), against
   one warm ``simulate()`` of the same scenario: target <= 5x;
2. :func:`docking.lincov` of every differentiable output under the
   dispersions of :mod:`benchmarks.targets` (m's velocity normal, m's attitude
   rotation, M's mass uniform), warm, against a 10^4-sample Monte Carlo of the
   same scenario and dispersions (``docking.sweep.sweep``, compiled, one
   process, warm): target >= 100x.

Writes ``benchmarks/results-sensitivity.json`` in the format of
``benchmarks/results.json`` (figure, baseline, target, met) and prints the
table.  Times are best-of-k.
"""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path

import casadi as ca
import numpy as np

from benchmarks import best_time, figure
from benchmarks.docking import scenario_dict
from benchmarks.targets import DISPERSIONS, table

NAME = "sensitivity"
RESULTS = Path(__file__).resolve().parent / "results-sensitivity.json"

OUTPUTS = ["contact.impulse", "contact.torque", "latch.impulse", "latch.torque", "maneuver.Omega_T"]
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


def measure(repeat: int = 5, samples: int = 10_000) -> dict:
    from docking import covariance as lc
    from docking import engine
    from docking import sensitivities as sn
    from docking import sweep as sw
    from docking.scenario import Scenario
    from docking.simulate import simulate

    d = scenario_dict()
    sc = Scenario.from_dict(d)
    st = engine.structure(sc)
    engine.is_compiled(st, True)  # simulate() runs the compiled engine (built once, cached)
    simulate(sc)
    t_sim = best_time(lambda: simulate(sc), 4 * repeat)
    t_vm = best_time(lambda: engine.function(st)(engine.pack(sc, st)), 2 * repeat)
    t0 = time.perf_counter()
    sens = sn.sensitivity(sc, OUTPUTS, WRT)
    first = time.perf_counter() - t0
    columns = sum(int(np.prod(np.shape(sens.inputs[k]))) for k in WRT)
    # compiled when its library is on disk (sensitivity(..., compiled=True) builds it once)
    t_jac = best_time(lambda: sn.sensitivity(sc, OUTPUTS, WRT), repeat)
    t_jac_vm = best_time(lambda: sn.sensitivity(sc, OUTPUTS, WRT, compiled=False), repeat)
    figs = [
        figure(
            f"sensitivity(): full Jacobian, 5 outputs x 9 inputs ({columns} columns), "
            "3-D docking, 2 controllers, warm",
            t_jac / t_sim,
            "x simulate()",
            5.0,
            "lower",
            "simulate() warm, compiled engine, the same scenario [ms]",
            t_sim * 1e3,
            jacobian_ms=t_jac * 1e3,
            jacobian_compiled=bool(t_jac < 0.5 * t_jac_vm),
            first_call_s=first,
            jacobian_vm_ms=t_jac_vm * 1e3,
            engine_vm_ms=t_vm * 1e3,
            vm_ratio=t_jac_vm / t_vm,
        )
    ]
    dd = dict(d, dispersions=DISPERSIONS)
    lc.lincov(dd)
    t_lc = best_time(lambda: lc.lincov(dd), repeat)
    sw.sweep(dd, 256, workers=1)  # compile / load the libraries
    t_mc = best_time(lambda: sw.sweep(dd, samples, workers=1), max(1, repeat // 3))
    figs.append(
        figure(
            f"lincov() of every output vs a {samples}-sample Monte Carlo, same scenario "
            "and dispersions",
            t_mc / t_lc,
            "x",
            100.0,
            "higher",
            f"docking sweep of {samples} samples, compiled, 1 process [s]",
            t_mc,
            lincov_ms=t_lc * 1e3,
        )
    )
    return {
        "machine": {
            "processor": platform.machine(),
            "cpus": os.cpu_count(),
            "load_average_1min_at_end": os.getloadavg()[0],
            "python": platform.python_version(),
            "casadi": ca.__version__,
            "numpy": np.__version__,
        },
        "figures": figs,
    }


_FIELDS = ("name", "value", "unit", "target", "better", "met", "baseline", "baseline_value")


def main(repeat: int | None = None) -> list[dict]:
    results = measure(repeat or 5)
    RESULTS.write_text(json.dumps(results, indent=2) + "\n")
    print(table(results))
    for f in results["figures"]:
        extra = {k: v for k, v in f.items() if k not in _FIELDS}
        print(f"  {f['name']}: {extra}")
    print(f"written {RESULTS.name}")
    return results["figures"]


if __name__ == "__main__":
    main()
