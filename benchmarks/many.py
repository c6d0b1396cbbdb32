"""``simulate_many`` against a Python loop of ``simulate()`` on the VM (issue 24).

1,000 variants of the built-in ``idss-3d`` (one engine structure: the
rendezvous mass, velocity and rate dispersed, seeded) are run

- by ``docking.simulate_many(scenarios)``, warm: the compiled engine mapped
  over the batch (its library built once per machine before the timing);
- by ``[docking.simulate(s) for s in scenarios]`` in a process of its own with
  an empty compiled cache (``DOCKING_CACHE_DIR`` an empty directory), so that
  each call runs the CasADi VM, as a user's loop does on a machine that has
  never compiled this structure; the loop alone is timed, after one untimed
  call that builds the VM graph.

Both sides get the same number of runs, interleaved (A B A B ...);
the figure is the ratio of the medians of the time per docking: target >= 10x.
Both sides' results agree (largest difference of Omega_T and the latch
impulse relative to the contact impulse is recorded).  Writes
``benchmarks/results-many.json`` and the README's table.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile

import numpy as np

from benchmarks import Side, figure
from benchmarks.targets import MANY as RESULTS
from benchmarks.targets import README, ROOT, load_results, machine, readme_with_table, table

NAME = "many"
SEED = 24


def variants(n: int, seed: int = SEED) -> list:
    import docking
    from docking.io.scenario import builtin_dict

    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        d = builtin_dict("idss-3d")
        d["rendezvous"]["mass"] = float(d["rendezvous"]["mass"]) * (
            1 + 0.05 * rng.standard_normal()
        )
        d["rendezvous"]["velocity"] = (
            np.asarray(d["rendezvous"]["velocity"], float) + 0.005 * rng.standard_normal(3)
        ).tolist()
        d["rendezvous"]["angular_velocity"] = (
            np.asarray(d["rendezvous"]["angular_velocity"], float) + 1e-4 * rng.standard_normal(3)
        ).tolist()
        out.append(docking.Scenario.from_dict(d, name=f"idss-3d-{k}"))
    return out


#: The baseline's process: an empty compiled cache, so simulate() runs the VM
#: (in this process the compiled library, once loaded, would be found).
_VM_LOOP = """
import json, sys, time
import numpy as np
from benchmarks.many import variants
import docking
scs = variants(int(sys.argv[1]))
docking.simulate(scs[0])  # the VM graph is built once, untimed (as the warm side)
t0 = time.perf_counter()
res = [docking.simulate(s) for s in scs]
dt = time.perf_counter() - t0
print(json.dumps({"time": dt, "Omega_T": [r.maneuver.Omega_T.tolist() for r in res],
                  "latch": [r.latch.impulse.tolist() for r in res],
                  "impulse": max(float(np.max(np.abs(r.contact.impulse))) for r in res)}))
"""


def _vm_loop(n: int) -> dict:
    with tempfile.TemporaryDirectory(prefix="docking-bench-vm-") as empty:
        env = {**os.environ, "DOCKING_CACHE_DIR": empty}
        out = subprocess.run(
            [sys.executable, "-c", _VM_LOOP, str(n)],
            env=env, capture_output=True, text=True, check=True, cwd=ROOT,
        )  # fmt: skip
    return json.loads(out.stdout)


def measure(n: int = 1000, runs: int = 5) -> dict:
    import time

    import docking

    scs = variants(n)
    many = docking.simulate_many(scs)  # builds the compiled engine once per machine, untimed
    t_many, t_vm, vm = [], [], None
    for _ in range(runs):  # interleaved: A B A B ...
        t0 = time.perf_counter()
        many = docking.simulate_many(scs)
        t_many.append(time.perf_counter() - t0)
        vm = _vm_loop(n)
        t_vm.append(vm["time"])
    agree = max(
        max(
            float(np.max(np.abs(a.maneuver.Omega_T - np.asarray(w)))) / 1e-3,
            float(np.max(np.abs(a.latch.impulse - np.asarray(li)))) / vm["impulse"],
        )
        for a, w, li in zip(many, vm["Omega_T"], vm["latch"], strict=True)
    )
    measured = Side(f"docking.simulate_many, {n} idss-3d variants, compiled engine, warm",
                    tuple(t_many))  # fmt: skip
    base = Side(
        f"[docking.simulate(s) for s in scenarios], {n} idss-3d variants, CasADi VM "
        "(empty compiled cache, its own process; the loop alone is timed)",
        tuple(t_vm),
    )
    fig = figure(
        f"simulate_many per docking, N = {n} idss-3d variants: x a simulate() loop on the VM",
        "x",
        10.0,
        "higher",
        "baseline / measured",
        measured,
        base,
        per_docking=measured.median / n,
        baseline_per_docking=base.median / n,
        agreement=agree,
        cases=n,
        seed=SEED,
    )
    return {"machine": machine(), "figures": [fig]}


def main(cases: int | None = None, repeat: int | None = None) -> list[dict]:
    results = measure(cases or 1000, repeat or 5)
    RESULTS.write_text(json.dumps(results, indent=2) + "\n")
    README.write_text(readme_with_table(README.read_text(), load_results()))
    print(table(results))
    print(f"written {RESULTS.name} and the table of README.md")
    return results["figures"]


if __name__ == "__main__":
    import sys

    figs = main()
    sys.exit(0 if all(f["met"] for f in figs) else 1)
