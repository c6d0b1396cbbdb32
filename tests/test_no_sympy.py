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
from docking.examples import example_1_contact, example_2_contact
r1, r2 = example_1_contact(), example_2_contact()
assert np.all(np.isfinite(r1.Omega0)) and np.all(np.isfinite(r2.torque))
assert not any(m == "sympy" or m.startswith("sympy.") for m in sys.modules)
print("ok")
"""


def test_runtime_needs_no_sympy():
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"
