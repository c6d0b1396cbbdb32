"""The impedance mechanism target (issue 23), beside its baseline in the same run.

``python -m benchmarks mechanism`` (part of ``make bench``) measures one
``simulate()`` of the built-in ``soft-capture`` (idss-3d with a soft-capture
ring's impedance; contact, the compliant retraction, the latch at the actual
state) through the public ``docking.simulate``, compiled and warm:
:func:`docking.phases.mechanism.prepare` compiles the impedance maneuver to
C once per machine (untimed; simulate()'s default ``compiled="cached"`` then
loads that library) and the first call is not timed either, against the
independent scipy formulation (:mod:`independent.mechanism`: two free rigid
bodies, 26 states, the same wrench law written without the product's code,
DOP853 at rtol 1e-12) on the same numbers: target >= 100x.

Until the built-in exists in the build (it is added by the same issue), the
benchmark runs on idss-3d with the contract's example ``[maneuver.mechanism]``
table and says so in the figure (``scenario``, ``note``).  Without the
impedance model in the build at all it reports that and measures nothing.

Both sides are timed the same number of times, interleaved
(:func:`benchmarks.sides`); the figure is the ratio of the medians, the range
over the run pairs beside it.  The agreement of both sides (Ω history,
mechanism torque, latch impulse and torque) is recorded with it.

Writes ``benchmarks/results-mechanism.json`` in the format of
``benchmarks/results.json`` and prints the table.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import sys

import numpy as np

from benchmarks import figure, save_results, sides
from benchmarks.targets import MECHANISM, machine, table

NAME = "mechanism"
RESULTS = MECHANISM
SCENARIO = "soft-capture"
TARGET = 100.0

#: The stand-in until ``soft-capture`` is a built-in: idss-3d with this table
#: (the contract's example: N/m x3 then N m/rad x3, port axes).
FALLBACK_MECHANISM = {
    "stiffness": [4e4, 4e4, 4e4, 2e4, 2e4, 2e4],
    "damping": [8e3, 8e3, 8e3, 3e3, 3e3, 3e3],
}


def have_mechanism() -> bool:
    """Whether this build has the impedance model (``ManeuverSpec.mechanism``)."""
    if importlib.util.find_spec("docking.phases.mechanism") is None:
        return False
    from docking.io.specs import ManeuverSpec

    return "mechanism" in {f.name for f in dataclasses.fields(ManeuverSpec)}


def scenario_dict() -> tuple[dict, str, str | None]:
    """The scenario dict, its name, and a note when it is the stand-in."""
    from docking.io.scenario import builtin_dict, builtin_names

    if SCENARIO in builtin_names():
        return builtin_dict(SCENARIO), SCENARIO, None
    d = builtin_dict("idss-3d")
    d["maneuver"]["mechanism"] = dict(FALLBACK_MECHANISM)
    note = (
        f"built-in {SCENARIO!r} not in this build: idss-3d with [maneuver.mechanism] "
        f"{FALLBACK_MECHANISM}"
    )
    return d, "idss-3d + [maneuver.mechanism]", note


def _rel(got, want, floor: float = 0.0) -> float:
    got, want = np.asarray(got, float), np.asarray(want, float)
    return float(np.max(np.abs(got - want)) / max(np.max(np.abs(want)), floor))


def agreement(res, ref: dict, d: dict) -> dict:
    """Largest differences of the two sides, each relative to the reference's size
    (impulses against m times 1 cm/s at the least)."""
    scale = float(d["rendezvous"]["mass"]) * 0.01
    mv = res.maneuver
    return {
        "Omega_relative": _rel(mv.Omega, ref["Omega"]),
        "mechanism_torque_relative": _rel(mv.mechanism_torque, ref["mechanism_torque"]),
        "latch_impulse_relative": _rel(res.latch.impulse, ref["latch"]["impulse"], scale),
        "latch_torque_relative": _rel(res.latch.torque, ref["latch"]["torque"], scale),
    }


def compiled_libraries() -> list[str]:
    """The compiled libraries of the runtime's cache this process has loaded
    (what ran, not what lies on disk); empty where /proc/self/maps cannot be read."""
    from pathlib import Path

    from docking.engine.compiled import cache_dir

    try:
        maps = Path("/proc/self/maps").read_text()
    except OSError:
        return []
    cache = str(cache_dir().resolve())
    fields = (line.split(maxsplit=5) for line in maps.splitlines())
    paths = {f[5] for f in fields if len(f) == 6 and f[5].endswith(".so")}
    return sorted(Path(p).name for p in paths if p.startswith(cache))


def loadavg() -> str | None:
    """/proc/loadavg at the end of the run (the machine is shared), or None."""
    try:
        with open("/proc/loadavg") as fh:
            return fh.read().strip()
    except OSError:
        return None


def bench_run(runs: int) -> dict:
    from docking.io.scenario import Scenario
    from docking.phases.simulate import simulate
    from independent import mechanism as im

    d, name, note = scenario_dict()
    sc = Scenario.from_dict(d)
    params = im.from_scenario(d)
    samples = int(d["maneuver"].get("samples", 201))
    from docking.phases import mechanism as mech

    print(
        f"mechanism: {name}: mechanism.prepare(sc): compiling the impedance maneuver to C "
        "(untimed; once per machine) ...",
        file=sys.stderr,
    )
    prepared = bool(mech.prepare(sc))
    res = simulate(sc)  # loads the compiled library, untimed
    print("mechanism: the independent reference (scipy DOP853, rtol 1e-12) ...", file=sys.stderr)
    ref = im.simulate(params, samples=samples, rtol=1e-12, atol=1e-14)
    agree = agreement(res, ref, d)
    print(f"mechanism: {runs} interleaved runs per side ...", file=sys.stderr)
    measured, base = sides(
        [
            (
                f"docking.simulate {name} (impedance mechanism, compiled by "
                "mechanism.prepare, warm)",
                lambda: simulate(sc),
            ),
            (
                "independent.mechanism (scipy DOP853, rtol 1e-12, 26 states)",
                lambda: im.simulate(params, samples=samples, rtol=1e-12, atol=1e-14),
            ),
        ],
        runs,
    )
    extra = {"note": note} if note else {}
    libraries = compiled_libraries()
    return figure(
        f"simulate() {name}, impedance mechanism (compiled, warm): x independent scipy",
        "x",
        TARGET,
        "higher",
        "baseline / measured",
        measured,
        base,
        scenario=name,
        agreement=agree,
        prepared=prepared,
        compiled=bool(libraries),
        compiled_libraries=libraries,
        reference_nfev=int(ref["nfev"]),
        peak_tracking_position=float(np.max(np.linalg.norm(ref["tracking_position"], axis=1))),
        loadavg=loadavg(),
        **extra,
    )


def measure(runs: int = 5) -> dict:
    return {"machine": machine(), "figures": [bench_run(runs)]}


def main(repeat: int | None = None) -> list[dict]:
    if not have_mechanism():
        print(
            "mechanism: skipped: this build has no impedance mechanism "
            "(docking.phases.mechanism, ManeuverSpec.mechanism)",
            file=sys.stderr,
        )
        return []
    results = measure(repeat or 5)
    save_results(RESULTS, results)
    print(table(dict(results, source=RESULTS.name)))
    return results["figures"]


if __name__ == "__main__":
    figs = main()
    sys.exit(0 if all(f["met"] for f in figs) else 1)
