"""The package loads its public names on first use (cold start of the CLI)."""

import subprocess
import sys

from tests.conftest import ROOT

SCRIPT = r"""
import sys
from docking.io.cli import main
import docking
assert main(["run", "paper-example-1"]) == 0
heavy = {"docking.studies", "docking.io.plots", "matplotlib", "pandas", "pyarrow",
         "dask", "tomli_w", "scipy", "sympy", "zipfile"}
loaded = sorted(heavy & set(sys.modules))
assert not loaded, loaded
# the modules behind a public function imported first: the name is still the function
import docking.io.latex, docking.phases.contact, docking.phases.latch
import docking.phases.simulate, docking.studies.optimize
for name in ("contact", "latch", "latex", "optimize", "simulate"):
    value = getattr(docking, name)
    assert callable(value) and value.__module__.endswith(f".{name}"), (name, value)
for name in docking.__all__:
    assert getattr(docking, name) is getattr(sys.modules[getattr(docking, name).__module__], name)
assert set(docking.__all__) <= set(dir(docking))
try:
    docking.no_such_name
except AttributeError as exc:
    assert "no_such_name" in str(exc)
else:
    raise AssertionError("no AttributeError")
print("ok")
"""


def test_cli_run_imports_only_what_it_uses_and_public_names_resolve():
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "ok"
