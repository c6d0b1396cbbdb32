"""Sweep benchmarks: the fast batch path of ``docking sweep``.

1. Batched contact, Eqs. (1)-(10): the compiled ``contact_prescribed`` mapped
   over blocks of cases through zero-copy buffers, one core, against a numpy
   baseline that stacks the 18x18 linear systems of the momentum balances
   (the formulation of :mod:`independent`) and calls batched ``numpy.linalg.solve``.
2. Full docking (contact, maneuver with 201 samples at rtol 1e-10, latch) of
   the dispersed ``benchmarks.docking`` scenario (control forces, loaded
   latch): a sweep on a local pool of 2 processes (pool start-up included;
   also shown without it, as it is paid once per sweep) and in this process,
   against the independent scipy formulation (:mod:`independent`, DOP853 at
   the same rtol) on one core.
3. ``docking sweep`` of 10^5 full dockings through the command line (wall
   time, progress bar on stderr), only with ``--cases 100000`` or more.

Every side runs the same number of times, interleaved, and the rates are at
the median time.

Run: ``python -m benchmarks sweep [--cases N]``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import independent as ind
from benchmarks import loaded_library, sides
from benchmarks.docking import scenario_dict
from docking.engine import api as engine
from docking.studies import sweep as sw

NAME = "sweep"

DISPERSIONS = {
    "rendezvous.velocity": {"distribution": "normal", "sigma": [0.01, 0.005, 0.005]},
    "rendezvous.angular_velocity": {"distribution": "normal", "sigma": 0.0005},
    "rendezvous.attitude": {"distribution": "rotation", "max_angle": 0.03},
    "rendezvous.inertia": {"distribution": "normal", "sigma": [500, 500, 500], "max_angle": 0.02},
    "main.mass": {"distribution": "uniform", "low": 58000.0, "high": 62000.0},
    "contact.main_point": {"distribution": "normal", "sigma": 0.02},
}


#: Cases per batched numpy solve of :func:`numpy_contact`: the 18x18 systems of
#: 10^6 cases would take 2.6 GB at once (``make bench`` peaked at 4 GB); in
#: pieces of 2^16 (170 MB) numpy still makes one batched LAPACK call per piece.
NUMPY_CHUNK = 1 << 16


def numpy_contact(a: dict, chunk: int = NUMPY_CHUNK) -> np.ndarray:
    """Eqs. (1)-(10) as batched 18x18 solves (the independent formulation,
    vectorised), ``chunk`` cases per batched solve; (n, 18) unknowns
    [V0, v0, Omega0, omega0, I_c, tau_c]."""
    n = a["M"].size
    if n <= chunk:
        return _numpy_contact(a)
    out = np.empty((n, 18))
    for lo in range(0, n, chunk):
        part = slice(lo, min(lo + chunk, n))
        out[part] = _numpy_contact({k: v[part] for k, v in a.items()})
    return out


def _numpy_contact(a: dict) -> np.ndarray:
    n = a["M"].size
    E = np.eye(3)

    def cross(w):
        K = np.zeros((w.shape[0], 3, 3))
        K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
        K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = w[:, 2], -w[:, 1], w[:, 0]
        return K

    C = a["C"]
    iM = C @ a["i"] @ np.swapaxes(C, 1, 2)
    P = -a["main_point"]
    p = -np.einsum("nij,nj->ni", C, a["rendezvous_point"])
    A = np.zeros((n, 18, 18))
    b = np.zeros((n, 18))
    M, m = a["M"][:, None, None], a["m"][:, None, None]
    s = [slice(3 * k, 3 * k + 3) for k in range(6)]
    V, v, Om, om, Ic, tc = s
    A[:, s[0], V], A[:, s[0], Ic], b[:, s[0]] = M * E, -E, a["M"][:, None] * a["U0"]
    A[:, s[1], v], A[:, s[1], Ic], b[:, s[1]] = m * E, E, a["m"][:, None] * a["u0"]
    A[:, s[2], Om], A[:, s[2], Ic], A[:, s[2], tc] = a["I"], cross(P), -E
    b[:, s[2]] = np.einsum("nij,nj->ni", a["I"], a["Lambda0"])
    A[:, s[3], om], A[:, s[3], Ic], A[:, s[3], tc] = iM, -cross(p), E
    b[:, s[3]] = np.einsum("nij,nj->ni", iM, a["lambda0"])
    A[:, s[4], v], A[:, s[4], om], A[:, s[4], V], A[:, s[4], Om] = E, cross(p), -E, -cross(P)
    b[:, s[4]] = a["qdot_c"]
    A[:, s[5], om], A[:, s[5], Om], b[:, s[5]] = E, -E, a["nu0"]
    return np.linalg.solve(A, b[..., None])[..., 0]


def bench_contact(n: int, repeat: int) -> dict:
    rng = np.random.default_rng(1)
    a = ind.random_contact_args(n, rng, distinct=64)
    out = engine.closed_form("contact_prescribed", a, n)  # compiles the block once
    z = numpy_contact(a)
    err = np.abs(out["impulse"] - z[:, 12:15]).max() / np.abs(z[:, 12:15]).max()
    del out, z  # 10^6 cases: 320 MB not to hold while the timed calls make their own
    c, np_ = sides(
        [
            (
                "closed_form contact_prescribed",
                lambda: engine.closed_form("contact_prescribed", a, n),
            ),
            ("numpy batched 18x18 solve", lambda: numpy_contact(a)),
        ],
        repeat,
    )
    return {
        "n": n,
        "runs": repeat,
        # what ran in this process (the lane kernel's library loaded), not what lies on disk
        "compiled": bool(loaded_library("contact_prescribed")),
        "casadi": n / c.median,
        "numpy": n / np_.median,
        "ratio": np_.median / c.median,
        "err": err,
    }


def _cold_setup() -> float:
    """Engine build and compilation of the benchmark sweep with an empty disk cache
    (a fresh process, so nothing is reused from this one)."""
    code = (
        "import time; t = time.perf_counter()\n"
        "from benchmarks.docking import scenario_dict\n"
        "from benchmarks.sweep import DISPERSIONS\n"
        "from docking.studies import sweep as sw\n"
        "d = scenario_dict(); d['dispersions'] = DISPERSIONS\n"
        "sw.run_chunk(sw.load_spec(d, seed=1), 0, 4)\n"
        "print(time.perf_counter() - t)\n"
    )
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "DOCKING_CACHE_DIR": tmp}
        out = subprocess.run(
            [sys.executable, "-c", code],
            check=True,
            capture_output=True,
            text=True,
            env=env,
            cwd=Path(__file__).resolve().parents[1],
        )
    return float(out.stdout.split()[-1])


def bench_docking(n: int, runs: int = 3) -> dict:
    d = scenario_dict()
    d["dispersions"] = DISPERSIONS
    spec = sw.load_spec(d, seed=1)
    # one-off: compile the libraries (cached on disk for the workers), outside the timings
    t = time.perf_counter()
    sw.run_chunk(spec, 0, 4)
    setup = time.perf_counter() - t
    cold = _cold_setup()
    s = ind.from_scenario(scenario_dict())
    one, startup, two, scipy = sides(
        [
            ("sweep, 1 process", lambda: sw.sweep(spec, n, workers=1)),
            # pool start-up alone (spawn, imports, engine build from the disk cache)
            ("pool start-up", lambda: sw.sweep(spec, 2, workers=2, chunk=1)),
            ("sweep, 2 processes", lambda: sw.sweep(spec, n, workers=2)),
            # the independent scipy formulation, same scenario and rtol, one core
            ("scipy", lambda: ind.simulate(s, samples=201, rtol=1e-10, atol=1e-13)),
        ],
        runs,
        warmup=False,  # run_chunk above built and loaded what the sweeps run
    )
    rate = 1.0 / scipy.median
    return {
        "n": n,
        "runs": runs,
        "setup": setup,
        "cold": cold,
        "startup": startup.median,
        "one_core": n / one.median,
        "two_cores": n / two.median,
        "two_cores_steady": n / max(two.median - startup.median, 1e-9),
        "scipy": rate,
        "ratio": n / two.median / rate,
        "ratio_per_core": n / one.median / rate,
    }


def bench_cli(n: int) -> float:
    d = scenario_dict()
    import tomli_w

    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "sweep.toml"
        p.write_text(tomli_w.dumps({**d, "dispersions": DISPERSIONS}))
        t = time.perf_counter()
        subprocess.run(
            [
                sys.executable,
                "-m",
                "docking",
                "sweep",
                str(p),
                "--samples",
                str(n),
                "--workers",
                "2",
                "--out",
                str(Path(tmp) / "r.parquet"),
            ],
            check=True,
        )
        return time.perf_counter() - t


def main(cases: int | None = None, repeat: int | None = None) -> None:
    r = repeat or 3
    if cases is not None and cases < 0:  # -1: contact only (quick check)
        print(bench_contact(1_000_000, r))
        return
    c = bench_contact(1_000_000, r)
    print(
        "sweep: batched contact, Eqs. (1)-(10), one core, "
        f"{c['n']} cases ({'compiled C' if c['compiled'] else 'CasADi VM'}), "
        f"median of {c['runs']} interleaved runs"
    )
    print(f"  docking (mapped, buffers)   {c['casadi'] / 1e6:8.2f} M cases/s   (target >= 5)")
    print(f"  numpy batched linalg.solve  {c['numpy'] / 1e6:8.2f} M cases/s")
    print(f"  ratio {c['ratio']:.1f}x (target >= 10x); max rel. difference {c['err']:.1e}")
    n = 4000 if cases is None else min(cases, 20000)
    f = bench_docking(n, r)
    print(
        "sweep: full docking (contact, maneuver 201 samples rtol 1e-10, latch), "
        f"{f['n']} dispersed cases"
    )
    print(
        f"  docking sweep, 2 processes  {f['two_cores']:8.0f} sims/s   (target >= 1000; "
        f"pool start-up {f['startup']:.2f} s included)"
    )
    print(f"    without the pool start-up {f['two_cores_steady']:8.0f} sims/s")
    print(f"  docking sweep, 1 process    {f['one_core']:8.0f} sims/s")
    print(
        f"  not timed above: engine build + compile {f['cold']:.2f} s from an empty disk "
        f"cache (once per machine), {f['setup']:.2f} s here; with a cold compile the "
        f"2-process figure would be {f['n'] / (f['n'] / f['two_cores'] + f['cold']):.0f} sims/s"
    )
    print(f"  scipy formulation, 1 core   {f['scipy']:8.1f} sims/s")
    print(
        f"  ratio {f['ratio']:.0f}x on 2 cores, {f['ratio_per_core']:.0f}x per core (target >= 10x)"
    )
    if cases is not None and cases >= 100_000:
        wall = bench_cli(cases)
        print(
            f"sweep: `docking sweep --samples {cases} --workers 2`: {wall:.1f} s wall "
            "(target < 180 s)"
        )
