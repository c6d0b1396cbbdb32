"""Full-docking benchmark: ``docking.phases.simulate`` against the scipy formulation of
:mod:`independent`.

The scenario is the built-in ``idss-3d`` case (non-principal inertias,
misaligned axes) with constant-velocity/constant-rate profiles (so the latch
carries loads) and two attitude control forces added, so the maneuver is
integrated from Eq. (16) with forces; 201 samples, rtol 1e-10.  Both sides
compute contact, maneuver and latch.

Equal accuracy: a reference solution is computed with the independent
formulation at rtol 1e-13; the runtime's error against it is measured, and the
scipy formulation is timed at the loosest tolerance (from a ladder) whose error
is no larger.  Both run the same number of times in the same process,
interleaved, on one core, and the speed-up is median over median; the
runtime's first call, which builds its integrator, is reported separately.

Run: ``python -m benchmarks.docking`` (or through ``make bench``).
"""

from __future__ import annotations

import time

import numpy as np

import independent as ind
from benchmarks import sides
from docking.io.scenario import Scenario, builtin_dict
from docking.phases.simulate import simulate

NAME = "docking"
SCIPY_LADDER = (1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12)


def scenario_dict() -> dict:
    d = builtin_dict("idss-3d")
    d["maneuver"]["samples"] = 201
    d["maneuver"]["rtol"] = 1e-10
    # Constant-rate profiles leave relative rates at T, so the latch carries loads.
    d["maneuver"]["translation"] = "constant-velocity"
    d["maneuver"]["rotation"] = "constant-rate"
    # Two thruster pairs on M holding attitude about E2 and E3 (Eq. 44 in 3-D).
    d["maneuver"]["force"] = [
        {
            "lever_arm": [-8.0, 2.0, 0.0],
            "direction": [0.0, 0.0, 1.0],
            "axis": [0.0, 1.0, 0.0],
            "k_attitude": 2.0e3,
            "k_rate": 8.0e4,
        },
        {
            "lever_arm": [-8.0, 0.0, 2.0],
            "direction": [0.0, 1.0, 0.0],
            "axis": [0.0, 0.0, -1.0],
            "k_attitude": 2.0e3,
            "k_rate": 8.0e4,
        },
    ]
    return d


def omega_impulse_error(Omega, impulse, ref) -> float:
    eO = np.max(np.abs(Omega - ref["Omega"])) / np.max(np.abs(ref["Omega"]))
    scale = max(np.max(np.abs(ref["latch"]["impulse"])), 1e-300)
    eI = np.max(np.abs(impulse - ref["latch"]["impulse"])) / scale
    return float(max(eO, eI))


def run(runs: int = 5) -> dict:
    d = scenario_dict()
    params = ind.from_scenario(d)
    samples = d["maneuver"]["samples"]
    ref = ind.simulate(params, samples=samples, rtol=1e-13, atol=1e-16)

    sc = Scenario.from_dict(d)
    t0 = time.perf_counter()
    res = simulate(sc)
    first = time.perf_counter() - t0
    err_rt = omega_impulse_error(res.maneuver.Omega, res.latch.impulse, ref)

    chosen = None
    for rtol in SCIPY_LADDER:
        out = ind.simulate(params, samples=samples, rtol=rtol, atol=rtol * 1e-4)
        err = omega_impulse_error(out["Omega"], out["latch"]["impulse"], ref)
        if err <= err_rt:
            chosen = (rtol, err)
            break
    if chosen is None:  # the ladder's tightest; report it as is
        rtol = SCIPY_LADDER[-1]
        chosen = (rtol, err)
    rtol_sp, err_sp = chosen
    rt, sp = sides(
        [
            ("docking.simulate", lambda: simulate(sc)),
            (
                "scipy two-body",
                lambda: ind.simulate(params, samples=samples, rtol=rtol_sp, atol=rtol_sp * 1e-4),
            ),
        ],
        runs,
    )
    t_rt, t_sp = rt.median, sp.median
    return {
        "scenario": "idss-3d, constant-rate profiles, 2 control forces, 201 samples",
        "runtime_rtol": d["maneuver"]["rtol"],
        "runtime_error": err_rt,
        "runtime_first_call_s": first,
        "runtime_s": t_rt,
        "scipy_rtol": rtol_sp,
        "scipy_error": err_sp,
        "scipy_s": t_sp,
        "speedup": t_sp / t_rt,
        "runs": runs,
        "runtime": rt.record(),
        "scipy": sp.record(),
    }


def report(r: dict) -> str:
    return "\n".join(
        [
            f"full docking ({r['scenario']}), median of {r['runs']} interleaved runs each",
            f"  docking.simulate  rtol {r['runtime_rtol']:.0e}: {r['runtime_s'] * 1e3:8.2f} ms/sim"
            f"  (first call {r['runtime_first_call_s'] * 1e3:.0f} ms),"
            f" error {r['runtime_error']:.1e}",
            f"  scipy two-body    rtol {r['scipy_rtol']:.0e}: {r['scipy_s'] * 1e3:8.2f} ms/sim"
            f"  error {r['scipy_error']:.1e}",
            f"  speed-up at equal accuracy: {r['speedup']:.0f}x (target >= 10x)",
        ]
    )


def main(repeat: int | None = None) -> None:
    print(report(run(5 if repeat is None else max(1, repeat))))


if __name__ == "__main__":
    main()
