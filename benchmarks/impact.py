"""Impact targets (issue 21), each beside its baseline in the same run.

``python -m benchmarks impact`` (part of ``make bench``) measures, on seeded
random 3-D impacts (:func:`independent.random_impacts`: masses 10..1e4 kg,
random inertias, attitudes and contact points, normals from head-on to
grazing, e in [0, 1]):

1. the closed-form paths of ``docking.contact(model="impact")`` through the
   public API, both ``Vehicle`` s built (validated) in the timing, N random
   cases, against a numpy batched 12 x 12 assemble-and-solve of the same
   impulse (the impact's analogue of the numpy 12 x 12 baseline of
   :mod:`benchmarks.contact`): the 12 x 12 mass matrix 𝕄 and the 3 x 12
   contact Jacobian J (u = J q) assembled, 𝕄 y = Jᵀ(...) solved by one batched
   ``np.linalg.solve`` (LAPACK per case), the impulse and q⁺ = q⁻ + 𝕄⁻¹JᵀΠ
   from it.  It yields V0, v0, Omega0, omega0 only.

   - ``friction = 0`` for every case (the frictionless closed form):
     P_n = -(1 + e) u⁻·n / nᵀKn, one right-hand side Jᵀn;
   - ``friction = inf`` for every case (the sticking closed form), on the
     cases whose u_n1 = n·K⁻¹u⁻ / n·K⁻¹n < 0 (the others are refused):
     K = J 𝕄⁻¹ Jᵀ (three right-hand sides), u⁺ = -e u_n1 n, Π = K⁻¹(u⁺ - u⁻).

   Target >= 30x each.  Whether the closed forms ran as compiled lane kernels
   (the closed form's ``contact_impact_*_lanes``, loaded in this process)
   or on the CasADi VM is recorded (``compiled``, ``path``) and named in the
   figure.
2. The general frictional path (0 < μ < inf, the cases' own μ) of
   ``contact(model="impact")``, batched over the cases, both ``Vehicle`` s
   built in the timing, against :func:`independent.impact` (scipy's
   impulse-space integration with regularised friction, rtol 1e-12, one case
   per call as written) on the same cases: target >= 100x.  Whether the
   compiled ``contact_impact`` library ran, or the CasADi VM, is recorded
   (``compiled``: the library loaded in this process).

Writes ``benchmarks/results-impact.json`` in the format of
``benchmarks/results.json`` (figure, both sides, target, met), the README's
performance table (:func:`benchmarks.targets.readme_with_table`, every
result file) and prints the table.  Both sides of a figure get the same
number of runs, interleaved (:func:`benchmarks.sides`), and the figure is
the ratio of their medians; the range over the run pairs is beside it.
The agreement of both sides (largest difference of V0, v0, Omega0, omega0
relative to the largest of them per case) is recorded with each figure.
"""

from __future__ import annotations

import os

import numpy as np

from benchmarks import figure, loaded_library, save_results, sides
from benchmarks.contact import _skew
from benchmarks.targets import IMPACT, machine, table

NAME = "impact"
RESULTS = IMPACT
SEED = 21


# --------------------------------------------------------------------------
# Cases


def random_cases(n: int, seed: int = SEED) -> dict[str, np.ndarray]:
    """``n`` random impacts (:func:`independent.random_impacts`, runtime's names)."""
    from independent import impact as ind

    return ind.random_impacts(np.random.default_rng(seed), n)


def take(d: dict[str, np.ndarray], mask: np.ndarray) -> dict[str, np.ndarray]:
    """The cases ``mask`` (boolean or indices) of a batch of cases."""
    return {k: a[mask] for k, a in d.items()}


def sticking_cases(d: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The cases of ``d`` with friction = inf whose points still approach once
    the slip is stopped (u_n1 < 0): the ones the sticking closed form takes."""
    mass, J, q = assemble(d)
    K = np.einsum("nij,njk->nik", J, np.linalg.solve(mass, np.swapaxes(J, 1, 2)))
    n = _unit(d["normal"])
    u = np.einsum("nij,nj->ni", J, q)
    kn = np.linalg.solve(K, n[..., None])[..., 0]
    un1 = np.einsum("nk,nk->n", kn, u) / np.einsum("nk,nk->n", kn, n)
    out = take(d, un1 < 0)
    out["friction"] = np.full(out["M"].shape[0], np.inf)
    return out


def frictional_cases(n: int, seed: int = SEED) -> dict[str, np.ndarray]:
    """The first ``n`` cases of the random draw with 0 < μ (< inf: every draw)."""
    d = random_cases(4 * n + 20, seed)
    keep = np.flatnonzero(d["friction"] > 0)[:n]
    return take(d, keep)


# --------------------------------------------------------------------------
# numpy baseline: the impulse from the 12x12 mass matrix


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def assemble(d: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(𝕄, J, q⁻) of shapes (N, 12, 12), (N, 3, 12), (N, 12); q = [V, Ω, v, ω]
    in main axes, u = J q the velocity of m's contact point relative to M's."""
    n = d["M"].shape[0]
    C = d["C"]
    eye = np.broadcast_to(np.eye(3), (n, 3, 3))
    mass = np.zeros((n, 12, 12))
    mass[:, 0:3, 0:3] = d["M"][:, None, None] * eye
    mass[:, 3:6, 3:6] = d["I"]
    mass[:, 6:9, 6:9] = d["m"][:, None, None] * eye
    mass[:, 9:12, 9:12] = C @ d["i"] @ np.swapaxes(C, 1, 2)
    r_m = np.einsum("nij,nj->ni", C, d["rendezvous_point"])
    J = np.concatenate([-eye, _skew(d["main_point"]), eye, -_skew(r_m)], axis=2)
    q = np.concatenate([d["U0"], d["Lambda0"], d["u0"], d["lambda0"]], axis=1)
    return mass, J, q


def numpy_frictionless(d: dict[str, np.ndarray]) -> np.ndarray:
    """q⁺ (N, 12) of the frictionless impact: 𝕄 y = Jᵀn, nᵀKn = (Jᵀn)·y,
    P_n = -(1 + e) u⁻·n / nᵀKn, q⁺ = q⁻ + P_n y."""
    mass, J, q = assemble(d)
    n = _unit(d["normal"])
    w = np.einsum("nij,ni->nj", J, n)  # Jᵀ n
    y = np.linalg.solve(mass, w[..., None])[..., 0]
    kn = np.einsum("nk,nk->n", w, y)
    un = np.einsum("nk,nk->n", w, q)  # u⁻·n = (Jᵀn)·q⁻
    P = -(1.0 + d["restitution"]) * un / kn
    return q + P[:, None] * y


def numpy_sticking(d: dict[str, np.ndarray]) -> np.ndarray:
    """q⁺ (N, 12) of the sticking impact: Y = 𝕄⁻¹Jᵀ, K = J Y, u_n1 =
    n·K⁻¹u⁻ / n·K⁻¹n, u⁺ = -e u_n1 n, Π = K⁻¹(u⁺ - u⁻), q⁺ = q⁻ + Y Π."""
    mass, J, q = assemble(d)
    n = _unit(d["normal"])
    Y = np.linalg.solve(mass, np.swapaxes(J, 1, 2))
    K = J @ Y
    u = np.einsum("nij,nj->ni", J, q)
    kn = np.linalg.solve(K, n[..., None])[..., 0]
    un1 = np.einsum("nk,nk->n", kn, u) / np.einsum("nk,nk->n", kn, n)
    u_plus = -(d["restitution"] * un1)[:, None] * n
    Pi = np.linalg.solve(K, (u_plus - u)[..., None])[..., 0]
    return q + np.einsum("nij,nj->ni", Y, Pi)


# --------------------------------------------------------------------------
# The two other sides


def public_impact(d: dict[str, np.ndarray]):
    """``docking.contact(model="impact")`` of the cases ``d`` through the public
    API, both Vehicles built (and so validated) here."""
    from docking import Vehicle, contact

    main = Vehicle(d["M"], d["I"], d["U0"], d["Lambda0"], name="main")
    rdv = Vehicle(d["m"], d["i"], d["u0"], d["lambda0"], d["C"], name="rendezvous")
    return contact(
        main,
        rdv,
        main_point=d["main_point"],
        rendezvous_point=d["rendezvous_point"],
        model="impact",
        normal=d["normal"],
        restitution=d["restitution"],
        friction=d["friction"],
    )


def _vehicles(d: dict[str, np.ndarray]):
    """Both ``Vehicle`` s of the cases ``d``, built (validated) as in :func:`public_impact`."""
    from docking import Vehicle

    main = Vehicle(d["M"], d["I"], d["U0"], d["Lambda0"], name="main")
    rdv = Vehicle(d["m"], d["i"], d["u0"], d["lambda0"], d["C"], name="rendezvous")
    return main, rdv


def _contact_of(main, rdv, d: dict[str, np.ndarray]):
    """``docking.contact(model="impact")`` of the cases ``d`` on Vehicles built already."""
    from docking import contact

    return contact(
        main,
        rdv,
        main_point=d["main_point"],
        rendezvous_point=d["rendezvous_point"],
        model="impact",
        normal=d["normal"],
        restitution=d["restitution"],
        friction=d["friction"],
    )


def parts(d: dict[str, np.ndarray], runs: int) -> dict[str, float]:
    """Where the measured side's time goes (median seconds of ``runs``
    interleaved runs each, recorded beside a figure, never part of it): both
    Vehicles built (their validation: one compiled pass over each vehicle's
    fields), and contact() on Vehicles built already (the checks of the other
    inputs, the closed form's lane kernel, the result)."""
    built = _vehicles(d)
    a, b = sides(
        [("vehicles", lambda: _vehicles(d)), ("contact", lambda: _contact_of(*built, d))],
        runs,
    )
    return {"vehicles_built": a.median, "contact_on_built_vehicles": b.median}


def scipy_impacts(d: dict[str, np.ndarray]) -> list[dict]:
    """:func:`independent.impact` of every case of ``d``, one call per case."""
    from independent import impact as ind

    return [ind.impact_case(ind.case(d, k)) for k in range(d["M"].shape[0])]


def _state(res) -> np.ndarray:
    """q⁺ = [V0, Omega0, v0, omega0] (N, 12) of a result (or a list of results)."""
    keys = ("V0", "Omega0", "v0", "omega0")
    if isinstance(res, list):
        return np.array([np.concatenate([r[k] for k in keys]) for r in res])
    return np.concatenate([getattr(res, k) for k in keys], axis=1)


def _agreement(a: np.ndarray, b: np.ndarray) -> float:
    """Largest |a - b| relative to the largest |b| of each case."""
    return float(np.max(np.abs(a - b) / np.max(np.abs(b), axis=1, keepdims=True)))


# --------------------------------------------------------------------------
# The figures


def bench_closed(n: int, runs: int) -> list[dict]:
    from docking.engine import api as engine

    d = random_cases(n)
    d0 = {**d, "friction": np.zeros(n)}
    dinf = sticking_cases(d)
    out = []
    for path, cases, baseline in (
        ("frictionless (friction = 0)", d0, numpy_frictionless),
        ("sticking (friction = inf, u_n1 < 0)", dinf, numpy_sticking),
    ):
        size = cases["M"].shape[0]
        res = public_impact(cases)  # compiles the lane kernels once (disk-cached), untimed
        agree = _agreement(_state(res), baseline(cases))
        measured, base = sides(
            [
                (f"contact() impact {path}, both Vehicles built, {size} cases",
                 lambda cases=cases: public_impact(cases)),
                (f"numpy batched 12x12 assemble + np.linalg.solve of the impulse, {size} cases",
                 lambda cases=cases, baseline=baseline: baseline(cases)),
            ],
            runs,
        )  # fmt: skip
        kind = path.split()[0]
        split = parts(cases, runs)
        # the lane kernel the path runs, loaded in this process: the compiled
        # path ran; else the CasADi VM did (a long batch needs no collision
        # matrix: the closed form's P_n, and for sticking its u^-.n, say
        # whether the points approach)
        compiled = {name: loaded_library(f"{name}_lanes") for name in (f"contact_impact_{kind}",)}
        ran = all(compiled.values())
        what = "compiled lane kernels" if ran else "CasADi VM"
        out.append(
            figure(
                f"contact() impact {kind}, N = {size}, {what}, incl. Vehicle validation: x numpy",
                "x",
                30.0,
                "higher",
                "baseline / measured",
                measured,
                base,
                rate=size / measured.median,
                baseline_rate=size / base.median,
                agreement=agree,
                cases=size,
                drawn=n,
                seed=SEED,
                compiled_block=engine.CLOSED_FORM_BLOCK,
                compiled=ran,
                compiled_libraries=compiled,
                path=what,
                parts_seconds=split,
            )
        )
    return out


def bench_general(n: int, runs: int) -> dict:
    d = frictional_cases(n)
    size = d["M"].shape[0]
    res = public_impact(d)  # compiles contact_impact once per machine (disk-cached), untimed
    ref = scipy_impacts(d)
    agree = _agreement(_state(res), _state(ref))
    imp = np.array([r["impulse"] for r in ref])
    agree_impulse = float(
        np.max(np.linalg.norm(res.impulse - imp, axis=1) / np.linalg.norm(imp, axis=1))
    )
    compiled = loaded_library("contact_impact-")
    what = "compiled C" if compiled else "CasADi VM" if compiled is False else "unknown"
    modes: dict[str, int] = {}
    for m in res.modes:
        key = "-".join(m)
        modes[key] = modes.get(key, 0) + 1
    measured, base = sides(
        [
            (f"contact() impact general frictional path ({what}), both Vehicles built, "
             f"{size} cases in one batch", lambda: public_impact(d)),
            (f"independent.impact (scipy impulse-space integration, regularised friction, "
             f"rtol 1e-12), {size} cases one by one", lambda: scipy_impacts(d)),
        ],
        runs,
    )  # fmt: skip
    return figure(
        f"contact() impact general frictional (0 < mu < inf), N = {size}, {what}: x scipy",
        "x",
        100.0,
        "higher",
        "baseline / measured",
        measured,
        base,
        rate=size / measured.median,
        baseline_rate=size / base.median,
        agreement=agree,
        agreement_impulse=agree_impulse,
        cases=size,
        seed=SEED,
        modes=modes,
        compiled=compiled,
        path=what,
    )


def measure(cases: int = 200_000, runs: int = 9, general_cases: int = 40) -> dict:
    # the machine is shared: its load (1, 5, 15 min) before and after, with the figures
    before = os.getloadavg() if hasattr(os, "getloadavg") else None
    figures = [*bench_closed(cases, runs), bench_general(general_cases, runs)]
    info = machine()
    info["load_average_at_start"] = before
    info["load_average_at_end"] = os.getloadavg() if hasattr(os, "getloadavg") else None
    return {"machine": info, "figures": figures}


def main(cases: int | None = None, repeat: int | None = None) -> list[dict]:
    results = measure(cases or 200_000, repeat or 9)
    save_results(RESULTS, results)
    print(table(results))
    return results["figures"]


if __name__ == "__main__":
    import sys

    figs = main()
    for f in figs:
        if not f["met"]:
            print(f"target missed on the median: {f['name']}", file=sys.stderr)
    sys.exit(0 if all(f["met"] for f in figs) else 1)
