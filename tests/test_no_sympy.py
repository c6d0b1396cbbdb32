"""The runtime evaluates with sympy import blocked (a fresh interpreter)."""

import subprocess
import sys

from tests.conftest import ROOT

SCRIPT = r"""
import builtins, sys
real_import = builtins.__import__
def guarded(name, *a, **k):
    if name == "sympy" or name.startswith("sympy."):
        raise ImportError("sympy is blocked in this test")
    return real_import(name, *a, **k)
builtins.__import__ = guarded
import numpy as np
import docking
from docking.io.cli import main
res = [docking.simulate(name) for name in ("paper-example-1", "paper-example-2", "idss-3d")]
assert all(np.all(np.isfinite(r.latch.impulse)) for r in res)
assert main(["run", "paper-example-2", "--json", "-"]) == 0
batch = docking.contact(
    docking.Vehicle(np.full(5, 2.0), np.eye(3), name="main"),
    docking.Vehicle(1.0, np.eye(3), [0.1, 0, 0], name="rendezvous"),
    main_point=[1, 0, 0], rendezvous_point=[-1, 0, 0], relative_velocity=[0, 0, 0],
    relative_angular_velocity=[0, 0, 0],
)
assert batch.impulse.shape == (5, 3)
docking.latex("all")
assert not any(m == "sympy" or m.startswith("sympy.") for m in sys.modules)
print("\nok")
"""


def test_runtime_needs_no_sympy():
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "ok"
