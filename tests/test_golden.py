"""Golden-directory test: regenerating gives exactly the committed generated/.

Two derivations are compared with the committed tree, each a full sympy
derivation in its own process with its own hash seed:

- the session's (tests/conftest.py ``rendered_tree``, in a pytest-xdist
  worker, which test_latex and test_accuracy read too);
- ``python -m derive.emit DIR``, the command of ``make regenerate-equations``,
  run after it in a fresh interpreter with a fixed ``PYTHONHASHSEED``.

The second reads sympy's LaTeX parses of the round-trip check from the run's
cache, which the first has just written: a parse is keyed by the exact text
and the sympy version, so a text that differs in any byte is parsed again,
and the check is the same; only the second Earley parse of identical text goes.

The manifest records the sympy and casadi versions the tree was emitted with;
an allowed upgrade (a patch release) changes them with identical equations,
so the versions are compared as information, not as a failure.
"""

import difflib
import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from tests.conftest import ROOT

GENERATED = ROOT / "generated"

#: Manifest entries that record the tools, not the equations.
VERSION_KEYS = ("sympy", "casadi")


def _without_versions(text: str) -> tuple[str, dict]:
    d = json.loads(text)
    versions = {k: d.pop(k, None) for k in VERSION_KEYS}
    return json.dumps(d, indent=1, sort_keys=True), versions


#: The regeneration's hash seed: fixed, so that this derivation's set and
#: dict orders are reproducible from run to run, while the session's (and the
#: committer's) are random.
HASH_SEED = "20261224"


def _tree(root: Path) -> dict[str, str]:
    return {
        p.relative_to(root).as_posix(): p.read_text()
        for p in sorted(root.rglob("*"))
        if p.is_file() and "__pycache__" not in p.parts
    }


@pytest.fixture(scope="module")
def fresh_tree(rendered_tree, tmp_path_factory) -> dict[str, str]:
    """The tree ``python -m derive.emit DIR`` writes (what `make
    regenerate-equations` runs: a full derivation), in a new interpreter.
    After the session's derivation (``rendered_tree``), whose LaTeX parses it
    finds in the run's cache (module docstring)."""
    out = tmp_path_factory.mktemp("regenerated")
    env = {**os.environ, "PYTHONHASHSEED": HASH_SEED}
    proc = subprocess.run(
        [sys.executable, "-m", "derive.emit", str(out)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=1800,
    )
    assert proc.returncode == 0, f"python -m derive.emit failed:\n{proc.stderr[-4000:]}"
    return _tree(out)


def _differences(files: dict[str, str]) -> list[str]:
    """How an emitted tree differs from the committed generated/ (empty: not at
    all); the tool versions of the manifest are reported, not compared."""
    committed = _tree(GENERATED)
    problems = []
    if "manifest.json" in files and "manifest.json" in committed:
        files = dict(files)
        files["manifest.json"], fresh = _without_versions(files["manifest.json"])
        committed["manifest.json"], old = _without_versions(committed["manifest.json"])
        if fresh != old:
            warnings.warn(
                f"generated/ was emitted with {old}, this environment has {fresh}: the "
                "equations are compared, the versions only reported",
                UserWarning,
                stacklevel=2,
            )
    for rel in sorted(set(files) | set(committed)):
        if rel not in committed:
            problems.append(f"missing from generated/: {rel}")
        elif rel not in files:
            problems.append(f"stale file in generated/ (no longer emitted): {rel}")
        elif files[rel] != committed[rel]:
            diff = difflib.unified_diff(
                committed[rel].splitlines(),
                files[rel].splitlines(),
                f"generated/{rel} (committed)",
                f"generated/{rel} (regenerated)",
                lineterm="",
                n=2,
            )
            problems.append("\n".join(list(diff)[:80]))
    return problems


OUT_OF_DATE = "generated/ is out of date with derive/. Run `make regenerate-equations` and commit."


def test_generated_tree_matches_a_fresh_regeneration(fresh_tree):
    problems = _differences(fresh_tree)
    assert not problems, OUT_OF_DATE + "\n\n" + "\n\n".join(problems)


def test_regeneration_is_deterministic(rendered_tree):
    """A second, independent derivation (the session's, conftest.rendered_tree,
    which test_latex and test_accuracy read too; in another process than the
    regeneration above, with a random hash seed) gives the same bytes: it
    equals the committed tree too, as the fresh regeneration does."""
    problems = _differences(rendered_tree)
    assert not problems, (
        "the session's derivation differs from generated/ "
        "(see test_generated_tree_matches_a_fresh_regeneration): "
        + OUT_OF_DATE
        + "\n\n"
        + "\n\n".join(problems)
    )


def test_a_tool_version_difference_alone_is_not_a_difference():
    text = (GENERATED / "manifest.json").read_text()
    d = json.loads(text)
    d["casadi"], d["sympy"] = "3.8.99", "1.14.99"  # an allowed patch upgrade
    assert _without_versions(json.dumps(d))[0] == _without_versions(text)[0]
    d["inputs_sha256"] = "0" * 64  # anything else still counts
    assert _without_versions(json.dumps(d))[0] != _without_versions(text)[0]
