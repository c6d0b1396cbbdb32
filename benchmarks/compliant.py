"""Compliant contact and capture targets (issue 22), each beside its baseline in the same run.

``python -m benchmarks compliant`` (part of ``make bench``) measures:

1. One ``probe-drogue`` capture phase (free flight, the bumps, the capture)
   through the public ``docking.capture`` (compiled, warm: the first call,
   which compiles or loads the library, is not timed), against the
   independent scipy formulation (:mod:`independent.compliant`: two free
   rigid bodies, its own events, DOP853 at rtol 1e-12) on the same numbers:
   target >= 50x.  Both sides are timed the same number of times,
   interleaved (:func:`benchmarks.sides`); the figure is the ratio of the
   medians, the range over the run pairs beside it.  The agreement of both
   sides (episode times, peak force, final state) is recorded with it.
2. A 10^4-sample capture-envelope sweep (``docking sweep`` of ``probe-drogue``
   with dispersions of m's velocity, rate and the friction, through the
   Python API, in this process): its wall and CPU time, the rate, the peak
   resident memory of the process (``resource.getrusage``: it holds every
   record), the capture probability with its Wilson 95 % interval.  Its
   baseline side is the nominal ``docking.capture`` run, timed as often.

Writes ``benchmarks/results-compliant.json`` in the format of
``benchmarks/results.json`` and prints the table.
"""

from __future__ import annotations

import math
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks import figure, save_results, sides
from benchmarks.targets import machine, table

NAME = "compliant"
RESULTS = Path(__file__).resolve().parent / "results-compliant.json"
SCENARIO = "probe-drogue"
SWEEP_SAMPLES = 10_000

DISPERSIONS = {
    "rendezvous.velocity": {"distribution": "normal", "sigma": [0.01, 0.01, 0.01]},
    "rendezvous.angular_velocity": {"distribution": "normal", "sigma": 0.002},
    "contact.friction": {"distribution": "uniform", "low": 0.05, "high": 0.3},
}


def scenario_dict() -> dict:
    from docking.io.scenario import builtin_dict

    return builtin_dict(SCENARIO)


def case_of(d: dict) -> dict:
    """The capture phase's numbers of a compliant scenario dict (independent.compliant's names)."""
    ct = d["contact"]
    case = {
        "main": d["main"],
        "rendezvous": d["rendezvous"],
        "position": d["rendezvous"]["position"],
        "probes": ct["probe"],
        "guides": ct["guide"],
        "capture": ct["capture"],
        "stiffness": ct["stiffness"],
        "friction": ct.get("friction", 0.0),
        "friction_velocity": ct.get("friction_velocity", 1e-3),
        "duration": ct["duration"],
    }
    for key in ("damping", "restitution"):
        if key in ct:
            case[key] = ct[key]
    return case


def product_capture(case: dict):
    """``docking.capture`` of ``case``, both Vehicles built (validated) here."""
    from docking import Vehicle, capture

    mn, rd = case["main"], case["rendezvous"]
    main = Vehicle(
        mn["mass"],
        mn["inertia"],
        mn.get("velocity", [0, 0, 0]),
        mn.get("angular_velocity", [0, 0, 0]),
        name="main",
    )
    rdv = Vehicle(
        rd["mass"],
        rd["inertia"],
        rd.get("velocity", [0, 0, 0]),
        rd.get("angular_velocity", [0, 0, 0]),
        rd.get("attitude"),
        name="rendezvous",
    )
    opts = {k: case[k] for k in ("damping", "restitution") if k in case}
    return capture(
        main,
        rdv,
        position=case["position"],
        probes=case["probes"],
        guides=case["guides"],
        capture=case["capture"],
        stiffness=case["stiffness"],
        friction=case["friction"],
        friction_velocity=case["friction_velocity"],
        duration=case["duration"],
        **opts,
    )


def agreement(res, ref: dict) -> dict:
    """Largest differences of the two sides: episode times [s], peak forces
    (relative), final state (relative to each vector's size)."""
    eps = list(zip(res.episodes, ref["episodes"], strict=False))
    times = [
        abs(a - b)
        for e, r in eps
        for a, b in ((e.start, r["start"]), (e.end, r["end"]))
        if not (math.isnan(a) and math.isnan(b))
    ]
    peaks = [abs(e.peak_normal_force / r["peak_normal_force"] - 1) for e, r in eps]
    peaks.append(abs(res.peak_contact_force / ref["peak_contact_force"] - 1))
    final = [
        float(np.max(np.abs(np.asarray(res.final[k]) - v)) / max(np.linalg.norm(v), 1e-3))
        for k, v in ref["final"].items()
    ]
    return {
        "same_captured": bool(res.captured == ref["captured"]),
        "bumps": [int(res.bumps), len(ref["episodes"])],
        "episode_time_s": max(times, default=0.0),
        "peak_force_relative": max(peaks),
        "final_state_relative": max(final),
    }


def bench_run(runs: int) -> dict:
    from independent import compliant as ic

    case = case_of(scenario_dict())
    print(f"compliant: {SCENARIO}: compiling/loading the capture (untimed) ...", file=sys.stderr)
    res = product_capture(case)  # compiles or loads the library once, untimed
    ref = ic.capture_case(case)
    agree = agreement(res, ref)
    load0 = list(os.getloadavg())
    measured, base = sides(
        [
            (f"docking.capture {SCENARIO} (compiled, warm), both Vehicles built",
             lambda: product_capture(case)),
            ("independent.compliant (scipy DOP853, rtol 1e-12, own events)",
             lambda: ic.capture_case(case)),
        ],
        runs,
    )  # fmt: skip
    return figure(
        f"docking.capture {SCENARIO}, one run (compiled, warm): x independent scipy",
        "x",
        50.0,
        "higher",
        "baseline / measured",
        measured,
        base,
        agreement=agree,
        captured=bool(res.captured),
        t_capture=float(res.t_capture),
        bumps=int(res.bumps),
        peak_contact_force=float(res.peak_contact_force),
        reference_nfev=int(ref["nfev"]),
        # the machine is shared: /proc/loadavg (1, 5, 15 min) around the timed runs
        load_average_before=load0,
        load_average_after=list(os.getloadavg()),
    )


def _rss_mb(who: int) -> float:
    """Peak resident set size [MB] (ru_maxrss is in kB on Linux)."""
    return resource.getrusage(who).ru_maxrss / 1024.0


def _sweep_spec(d: dict, table_: dict):
    """The sweep's spec, and a note if the scenario had to be changed to run.

    The chain's inner scenario (after the capture) refused ``limits.contact_force``
    in the build this was written against (``limits.contact_force: only a
    compliant contact loads it``); a limit changes no record but the exit
    status, so it is then dropped for the sweep and the figure says so.
    """
    from docking.io.specs import ScenarioError
    from docking.studies import sweep as sw

    spec = sw.load_spec({**d, "dispersions": table_}, seed=22)
    try:
        sw.run_chunk(spec, 0, 4)  # warm: compiles or loads the libraries
        return spec, None
    except ScenarioError as exc:
        if "limits.contact_force" not in str(exc) or "contact_force" not in d.get("limits", {}):
            raise
    limits = {k: v for k, v in d["limits"].items() if k != "contact_force"}
    spec = sw.load_spec({**d, "limits": limits, "dispersions": table_}, seed=22)
    sw.run_chunk(spec, 0, 4)
    return spec, "limits.contact_force dropped: the run after the capture refused it"


def bench_sweep(samples: int, runs: int, workers: int = 2) -> dict:
    from docking.io.scenario import Scenario
    from docking.phases.simulate import simulate
    from docking.studies import dispersions as dsp
    from docking.studies import sweep as sw

    d = scenario_dict()
    table_ = dict(DISPERSIONS)
    if "rendezvous.position" in dsp.KEYS:
        table_["rendezvous.position"] = {"distribution": "normal", "sigma": [0.0, 0.03, 0.03]}
    print(f"compliant: {SCENARIO} sweep: compiling (untimed) ...", file=sys.stderr)
    spec, note = _sweep_spec(d, table_)
    sc = Scenario.from_dict(spec.scenario)
    simulate(sc)
    last = {}

    def run_sweep():
        c0 = time.process_time()
        t0 = time.perf_counter()
        last["result"] = sw.sweep(spec, samples, workers=workers)
        last["wall"] = time.perf_counter() - t0
        last["cpu_self"] = time.process_time() - c0

    print(
        f"compliant: the {samples}-sample sweep, {workers} workers, {runs} run(s) ...",
        file=sys.stderr,
    )
    children0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    measured, base = sides(
        [
            (f"docking sweep {SCENARIO}, {samples} samples, {workers} workers (Python API)",
             run_sweep),
            (f"simulate() of the nominal {SCENARIO} (capture, maneuver, latch), one call",
             lambda: simulate(sc)),
        ],
        runs,
        warmup=False,
    )  # fmt: skip
    children1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cols = last["result"].columns
    extra = {}
    if "captured" in cols:
        cap = np.asarray(cols["captured"], bool)
        k, n = int(cap.sum()), int(cap.size)
        lo, hi = sw.wilson(k, n)
        extra.update(captured=k, capture_probability=k / n, wilson95=[lo, hi])
    for key in ("bumps", "peak_contact_force", "t_capture"):
        if key in cols:
            x = np.asarray(cols[key], float)
            x = x[np.isfinite(x)]
            if x.size:
                extra[key] = {"median": float(np.median(x)), "max": float(np.max(x))}
    if note:
        extra["scenario_change"] = note
    cpu_children = (children1.ru_utime + children1.ru_stime) - (
        children0.ru_utime + children0.ru_stime
    )
    return figure(
        f"docking sweep {SCENARIO}, {samples} capture envelopes (capture, maneuver, latch), "
        f"{workers} workers, Python API",
        "samples/s",
        1.0,
        "higher",
        "scale / measured",
        measured,
        base,
        scale=float(samples),
        samples=samples,
        workers=workers,
        dispersions=sorted(table_),
        wall_s=last["wall"],
        cpu_s_this_process=last["cpu_self"],
        cpu_s_workers=cpu_children / runs,
        peak_rss_mb_this_process=_rss_mb(resource.RUSAGE_SELF),
        peak_rss_mb_largest_worker=_rss_mb(resource.RUSAGE_CHILDREN),
        memory_note="peak resident set sizes (resource.getrusage ru_maxrss): this process, "
        "which holds every record, and the largest worker process",
        target_note="no target in the issue (the sweep must complete); 1 sample/s is a floor",
        **extra,
    )


#: Samples of the short sweep that re-measures the per-sample cost when the
#: recorded 10^4-sample figure is carried over (``--cases 0``).
SHORT_SWEEP = 400


def carried_sweep(runs: int) -> dict:
    """The recorded 10^4-sample sweep figure (it takes ~15 minutes on the shared
    machine), kept as measured, with the per-sample wall time of a
    SHORT_SWEEP-sample sweep of this build beside it (same spec and workers)."""
    import json

    old = json.loads(RESULTS.read_text())
    fig = next(f for f in old["figures"] if f["name"].startswith("docking sweep"))
    short = bench_sweep(SHORT_SWEEP, runs)
    return dict(
        fig,
        carried_over="the 10^4-sample sweep was not re-run with this build: its figure is "
        "the recorded one; per_sample_s_this_build is a short sweep's, measured now",
        per_sample_s_recorded=fig["wall_s"] / fig["samples"],
        per_sample_s_this_build=short["wall_s"] / short["samples"],
        short_sweep_samples=short["samples"],
        short_sweep_load_average_1min=os.getloadavg()[0],
    )


def measure(runs: int = 7, samples: int = SWEEP_SAMPLES, sweep_runs: int = 1) -> dict:
    sweep = carried_sweep(sweep_runs) if samples == 0 else bench_sweep(samples, sweep_runs)
    return {"machine": machine(), "figures": [bench_run(runs), sweep]}


def main(cases: int | None = None, repeat: int | None = None) -> list[dict]:
    """``cases``: the sweep's samples (default 10^4; 0 keeps the recorded sweep
    figure and re-measures its per-sample cost on SHORT_SWEEP samples)."""
    sweep_runs = 1 if repeat is None else max(1, repeat // 3)
    results = measure(repeat or 7, SWEEP_SAMPLES if cases is None else cases, sweep_runs)
    save_results(RESULTS, results)
    # the README's table lists benchmarks.targets.OTHER_RESULTS: once this file is
    # among them, ``python -m benchmarks.targets --readme`` adds these rows
    print(table(dict(results, source=RESULTS.name)))
    return results["figures"]


if __name__ == "__main__":
    figs = main()
    sys.exit(0 if all(f["met"] for f in figs) else 1)
