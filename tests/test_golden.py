"""Golden-directory test: regenerating gives exactly the committed generated/."""

import difflib

from derive.emit import build_all, render
from tests.conftest import ROOT

GENERATED = ROOT / "generated"


def test_generated_tree_matches_a_fresh_regeneration():
    files = render(build_all())
    committed = {
        p.relative_to(GENERATED).as_posix(): p.read_text()
        for p in sorted(GENERATED.rglob("*"))
        if p.is_file() and "__pycache__" not in p.parts
    }
    problems = []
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
    assert not problems, (
        "generated/ is out of date with derive/. Run `make regenerate-equations` and commit.\n\n"
        + "\n\n".join(problems)
    )


def test_regeneration_is_deterministic():
    assert render(build_all()) == render(build_all())
