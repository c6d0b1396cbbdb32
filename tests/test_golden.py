"""Golden-directory test: regenerating gives exactly the committed generated/.

The session's derivation (tests/conftest.py ``rendered_tree``: a full sympy
derivation of every closed form and its LaTeX, in a pytest-xdist worker,
which test_latex and test_accuracy read too) is written by the command of
``make regenerate-equations`` (``python -m derive.emit DIR``'s own argument
parsing and writer) into a temporary directory and compared, byte for byte,
with the committed tree.

That is also the determinism check: the committed tree is what
``make regenerate-equations`` wrote in another process, with its own random
hash seed and with the examples fragment computed in a forked worker
(``derive.emit.regenerate``); the session derives in this run's worker, with
another random hash seed, as ``render(build_all())`` with no worker started
ahead.  Set and dict orders, the scheduling of the workers and the cache of
LaTeX parses (keyed by the exact text and the sympy version) would each show
here as a difference.

The manifest records the sympy and casadi versions the tree was emitted with;
an allowed upgrade (a patch release) changes them with identical equations,
so the versions are compared as information, not as a failure.
"""

import difflib
import json
import os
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


def _tree(root: Path) -> dict[str, str]:
    return {
        p.relative_to(root).as_posix(): p.read_text()
        for p in sorted(root.rglob("*"))
        if p.is_file() and "__pycache__" not in p.parts
    }


@pytest.fixture(scope="module")
def fresh_tree(rendered_tree, tmp_path_factory) -> dict[str, str]:
    """The session's derivation as ``python -m derive.emit DIR`` writes it
    (its ``main``, with the derivation it would compute given), over a stale
    file that the writer must remove; read back from the disk."""
    from derive.emit import __main__ as command

    out = tmp_path_factory.mktemp("regenerated")
    (out / "casadi").mkdir()
    stale = out / "casadi" / "no_longer_emitted.py"
    stale.write_text("# a function derive/ no longer registers\n")
    mp = pytest.MonkeyPatch()
    mp.setattr(command, "regenerate", lambda: dict(rendered_tree))
    try:
        assert command.main([str(out)]) == 0
    finally:
        mp.undo()
    assert not stale.exists(), "the writer left a file that is no longer emitted"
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


def test_the_session_derives_with_a_random_hash_seed():
    """The determinism check above needs the session's set and dict orders to
    be its own (not a fixed seed shared with the committer's run)."""
    assert sys.flags.hash_randomization
    assert os.environ.get("PYTHONHASHSEED", "random") == "random"


def test_a_tool_version_difference_alone_is_not_a_difference():
    text = (GENERATED / "manifest.json").read_text()
    d = json.loads(text)
    d["casadi"], d["sympy"] = "3.8.99", "1.14.99"  # an allowed patch upgrade
    assert _without_versions(json.dumps(d))[0] == _without_versions(text)[0]
    d["inputs_sha256"] = "0" * 64  # anything else still counts
    assert _without_versions(json.dumps(d))[0] != _without_versions(text)[0]
