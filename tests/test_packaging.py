"""The wheel carries the generated functions, LaTeX and built-in scenarios."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import zipfile

import pytest

from tests.conftest import ROOT


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    # pip builds a local tree in place (build/, *.egg-info): build a copy, so
    # the checkout is left as it was.
    src = tmp_path_factory.mktemp("source") / "docking-dynamics"
    shutil.copytree(
        ROOT,
        src,
        ignore=shutil.ignore_patterns(
            ".git", ".venv", "build", "*.egg-info", "demo-output", "__pycache__", ".*_cache"
        ),
    )
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-v",  # the build backend's own output, to look for its warnings
            "-w",
            str(out),
            str(src),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    if p.returncode != 0 and "No module named" in p.stderr:
        pytest.skip(f"cannot build a wheel here: {p.stderr.strip().splitlines()[-1]}")
    assert p.returncode == 0, p.stderr
    (whl,) = out.glob("*.whl")
    return zipfile.ZipFile(whl), p.stdout + p.stderr


def test_wheel_contains_generated_functions_and_scenarios(wheel):
    wheel, _ = wheel
    names = set(wheel.namelist())
    manifest = json.loads(wheel.read("docking/_generated/manifest.json"))
    for fn in manifest["functions"].values():
        assert f"docking/_generated/{fn['file']}" in names
    for path in manifest["files"]:
        assert f"docking/_generated/{path}" in names, path
    # the lane kernels' C, which the runtime compiles on the user's machine
    kernels = [p for p in manifest["files"] if p.startswith("c/") and p.endswith(".c")]
    assert "c/contact_prescribed_lanes.c" in kernels and "c/check_vehicle_lanes.c" in kernels
    from docking.io.scenario import builtin_names

    for name in builtin_names():
        assert f"docking/scenarios/{name}.toml" in names
    assert any(n.endswith("entry_points.txt") for n in names)
    assert (
        "docking = docking.io.cli:main"
        in wheel.read(next(n for n in names if n.endswith("entry_points.txt"))).decode()
    )


def test_wheel_ships_only_the_runtime(wheel):
    wheel, _ = wheel
    tops = {n.split("/")[0] for n in wheel.namelist()}
    assert {t for t in tops if not t.endswith(".dist-info")} == {"docking"}, tops


def test_the_build_prints_no_setuptools_warning(wheel):
    _, log = wheel
    for needle in ("SetuptoolsDeprecationWarning", "Package would be ignored", "is deprecated"):
        assert needle not in log, needle
