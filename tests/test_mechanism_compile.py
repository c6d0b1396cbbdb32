"""``docking compile`` of an impedance-mechanism scenario (issue 23): it
compiles the impedance maneuver through ``docking.phases.mechanism.prepare``,
saying so on stderr, and a second run finds the library on disk.  Run in a
subprocess with its own empty cache directory, so that the first run must
build."""

from __future__ import annotations

import os
import subprocess
import sys


def _compile(cache) -> subprocess.CompletedProcess:
    env = {**os.environ, "DOCKING_CACHE_DIR": str(cache)}
    code = "from docking.io.cli import main; raise SystemExit(main(['compile', 'soft-capture']))"
    return subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600
    )


def test_compile_builds_the_impedance_maneuver_once(tmp_path):
    first = _compile(tmp_path)
    assert first.returncode == 0, first.stderr
    assert "compiling the impedance maneuver to C (once per machine" in first.stderr
    assert "compiled for docking run, simulate (impedance mechanism)" in first.stderr
    assert any(tmp_path.rglob("*.so")), list(tmp_path.rglob("*"))
    second = _compile(tmp_path)
    assert second.returncode == 0, second.stderr
    assert "already compiled for docking run, simulate (impedance mechanism)" in second.stderr
    assert "compiling" not in second.stderr
