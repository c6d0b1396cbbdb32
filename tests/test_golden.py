"""Golden-directory test: regenerating gives exactly the committed generated/.

The manifest records the sympy and casadi versions the tree was emitted with;
an allowed upgrade (a patch release) changes them with identical equations,
so the versions are compared as information, not as a failure.
"""

import difflib
import functools
import json
import warnings

import pytest

from derive.emit import regenerate
from tests.conftest import ROOT

GENERATED = ROOT / "generated"

#: Manifest entries that record the tools, not the equations.
VERSION_KEYS = ("sympy", "casadi")


def _without_versions(text: str) -> tuple[str, dict]:
    d = json.loads(text)
    versions = {k: d.pop(k, None) for k in VERSION_KEYS}
    return json.dumps(d, indent=1, sort_keys=True), versions


@functools.cache
def _fresh() -> dict[str, str]:
    """One regeneration as `make regenerate-equations` does it (a full derivation)."""
    return regenerate()


def _differences(files: dict[str, str]) -> list[str]:
    """How an emitted tree differs from the committed generated/ (empty: not at
    all); the tool versions of the manifest are reported, not compared."""
    committed = {
        p.relative_to(GENERATED).as_posix(): p.read_text()
        for p in sorted(GENERATED.rglob("*"))
        if p.is_file() and "__pycache__" not in p.parts
    }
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


# A work unit of its own for pytest-xdist (tests/conftest.py): this derivation
# runs on one worker while the session's (derived_forms) runs on the other.
@pytest.mark.xdist_group("golden-regeneration")
def test_generated_tree_matches_a_fresh_regeneration():
    problems = _differences(_fresh())
    assert not problems, OUT_OF_DATE + "\n\n" + "\n\n".join(problems)


def test_regeneration_is_deterministic(rendered_tree):
    """A second, independent derivation (the session's, conftest.rendered_tree,
    which test_latex and test_accuracy read too; under pytest-xdist in another
    process, with its own hash seed) gives the same bytes: it equals the
    committed tree too, as the fresh regeneration of the test above does."""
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
