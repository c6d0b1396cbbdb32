"""The README and docs/ say what the code does: the Python example runs as
printed, the printed `docking run paper-example-1` is the command's output, the
example scenario is the built-in, and every relative link resolves."""

import re
import sys
from pathlib import Path

import numpy as np

from tests.conftest import ROOT

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

README = ROOT / "README.md"


def _block(pattern: str) -> str:
    m = re.search(pattern, README.read_text(), re.S)
    assert m, f"README.md has no block matching {pattern!r}"
    return m.group(1)


def test_readme_api_example_runs_and_its_comment_holds():
    code = _block(r"## Python API in ten lines\n\n```python\n(.*?)```")
    assert len(code.strip().splitlines()) <= 12
    ns: dict = {}
    exec(compile(code, "README.md", "exec"), ns)
    res, out = ns["res"], ns["out"]
    # Eq. (9): the impulse on M is M (V0 - U0); the comment claims Eq. (48) for the latch.
    assert np.allclose(res.impulse, 5000.0 * (res.V0 - np.array([0.2, 0, 0])))
    from docking.io.scenario import builtin

    sc = builtin("paper-example-1")
    nu = sc.contact.relative_velocity[1]
    assert np.allclose(out["latch"]["impulse"], [0, float(sc.main.mass) * nu / 2, 0])


def test_readme_run_block_is_the_commands_output(capsys):
    printed = _block(r"```text\n\$ docking run paper-example-1\n(.*?)```").splitlines()
    assert len(printed) > 20  # the whole summary, not a fragment of it
    from docking.io.cli import main

    assert main(["run", "paper-example-1"]) == 0
    got = capsys.readouterr().out.splitlines()
    for i, (want, line) in enumerate(zip(printed, got, strict=False), start=1):
        assert line == want, f"README line {i} of the run block differs:\n{want}\n{line}"
    assert len(got) == len(printed), "the README's run block and the output differ in length"


def test_readme_scenario_example_is_paper_example_1():
    """The TOML of "Scenario files" leaves out only defaults: it runs as the built-in."""
    from docking import Scenario, simulate

    text = _block(r"## Scenario files\n.*?```toml\n(.*?)```")
    ours = simulate(Scenario.from_dict(tomllib.loads(text))).to_dict()
    ref = simulate("paper-example-1").to_dict()
    for phase in ("contact", "maneuver", "latch", "peaks"):
        assert ours[phase].keys() == ref[phase].keys(), phase
        for key, value in ref[phase].items():
            np.testing.assert_array_equal(ours[phase][key], value, err_msg=f"{phase}.{key}")


#: A Markdown link or image target: [text](target) or ![alt](target).
_LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def _documents() -> list[Path]:
    return [README, *sorted((ROOT / "docs").glob("*.md"))]


def _anchors(doc: Path) -> set[str]:
    """The anchors of a page's headings, as GitHub spells them."""
    text = re.sub(r"```.*?```", "", doc.read_text(), flags=re.S)
    out = set()
    for title in re.findall(r"^#+ (.*)$", text, re.M):
        slug = re.sub(r"[^\w\- ]", "", title.strip().lower().replace("`", ""))
        out.add(slug.replace(" ", "-"))
    return out


def test_every_relative_link_of_readme_and_docs_resolves():
    checked = 0
    for doc in _documents():
        for target in _LINK.findall(doc.read_text()):
            if re.match(r"[a-z]+:", target):
                continue  # a URL
            file, _, anchor = target.partition("#")
            path = (doc.parent / file).resolve() if file else doc
            where = f"{doc.relative_to(ROOT)}: {target}"
            assert path.is_file(), f"{where} is not a file"
            assert ROOT in path.parents, f"{where} leaves the repository"
            if anchor and path.suffix == ".md":
                assert anchor in _anchors(path), f"{where}: no such heading"
            checked += 1
    assert checked > 20  # the README and docs link to each other and to their figures


def test_readme_is_short_and_names_no_shared_path():
    text = README.read_text()
    assert len(text.splitlines()) < 400
    for doc in _documents():
        assert "../shared" not in doc.read_text(), doc.name
