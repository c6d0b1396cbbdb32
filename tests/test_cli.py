"""The ``docking`` command line, run in subprocesses as a user would."""

from __future__ import annotations

import functools
import json
import math
import re
import subprocess
import sys

import numpy as np
import pytest

from tests.conftest import ROOT

#: The built-ins with a maneuver and a latch (figures, latch loads).
DOCKINGS = ("paper-example-1", "paper-example-2", "idss-3d", "torque-free-capture")
#: Every built-in, as `docking examples` lists them (impact-bounce: an impact alone;
#: probe-drogue: compliant contact until capture, tests/test_compliant_io.py).
BUILTINS = (*DOCKINGS, "impact-bounce", "probe-drogue", "soft-capture")


def docking(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "docking", *args],
        cwd=cwd or ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )


def no_traceback(p: subprocess.CompletedProcess) -> None:
    assert "Traceback" not in p.stderr and "Traceback" not in p.stdout, p.stderr


def test_run_example_1_json_latch_impulse_is_M_nu_over_2():
    p = docking("run", "paper-example-1", "--json", "-")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert set(d) == {"contact", "maneuver", "latch", "peaks", "limits", "meta"}
    # The scenario's own values, read back through the CLI (not hard-coded).
    from docking.io.scenario import builtin

    sc = builtin("paper-example-1")
    M = float(sc.main.mass)
    closing_rate = float(np.asarray(sc.contact.relative_velocity)[1])
    expected = [0.0, M * closing_rate / 2, 0.0]
    assert np.allclose(d["latch"]["impulse"], expected, rtol=1e-9, atol=1e-9 * M * closing_rate)


@pytest.fixture(scope="module")
def plotted(tmp_path_factory):
    out = {}
    for name in DOCKINGS:
        d = tmp_path_factory.mktemp(name)
        out[name] = (docking("run", name, "--plot", str(d)), d)
    return out


@pytest.mark.parametrize("name", DOCKINGS)
def test_run_each_builtin_exits_0_and_writes_readable_figures(plotted, name):
    p, d = plotted[name]
    assert p.returncode == 0, p.stderr
    no_traceback(p)
    for word in ("contact impulse on M", "latch impulse on M", "N s", "rad/s", "J"):
        assert word in p.stdout
    images = sorted(d.glob("*.png"))
    assert len(images) == 4
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.image as mpimg

    for img in images:
        a = mpimg.imread(img)
        assert a.ndim == 3 and a.shape[0] > 100 and a.shape[1] > 100
        assert a.std() > 0.01, f"{img.name} looks blank"


def test_svg_format(tmp_path):
    p = docking("run", "paper-example-2", "--plot", str(tmp_path), "--format", "svg")
    assert p.returncode == 0, p.stderr
    svgs = sorted(tmp_path.glob("*.svg"))
    assert len(svgs) == 4 and all(s.read_text().lstrip().startswith("<?xml") for s in svgs)


def test_examples_lists_every_builtin_with_a_description():
    p = docking("examples")
    assert p.returncode == 0
    lines = p.stdout.strip().splitlines()
    assert [ln.split()[0] for ln in lines] == list(BUILTINS)
    assert all(len(ln.split()) > 3 for ln in lines)


def test_show_round_trips_through_check(tmp_path):
    p = docking("show", "idss-3d")
    assert p.returncode == 0
    f = tmp_path / "mine.toml"
    f.write_text(p.stdout)
    c = docking("check", str(f))
    assert c.returncode == 0 and "OK" in c.stdout, c.stderr


@functools.cache
def _shown(name: str) -> str:
    """``docking show NAME`` (one subprocess per run, when a test first needs it,
    not at collection in every worker)."""
    return docking("show", name).stdout


def _scenario_text(**edits: str) -> str:
    """paper-example-1 as TOML with line-level replacements."""
    text = _shown("paper-example-1")
    for old, new in edits.items():
        assert old in text, old
        text = text.replace(old, new, 1)
    return text


#: case -> (the file: TOML text, or line edits of paper-example-1 as ``docking
#: show`` prints it, made in the test; the key the error must name).
BAD = {
    "toml-syntax": ("[main\nmass = 1\n", r"not valid TOML"),
    "unknown-key": ({"[main]\n": "[main]\ncolour = 'red'\n"}, r"main\.colour"),
    "missing-mass": ({"[main]\nmass = 1000.0\n": "[main]\n"}, r"main\.mass"),
    "negative-mass": (
        {"[main]\nmass = 1000.0": "[main]\nmass = -1000.0"},
        r"main\.mass",
    ),
    "non-spd-inertia": (
        {
            "[main]\nmass = 1000.0\ninertia = [[1200.0,": (
                "[main]\nmass = 1000.0\ninertia = [[-1200.0,"
            )
        },
        r"main\.inertia",
    ),
    "two-vector": (
        {"velocity = [0.5, 0.0, 0.0]": "velocity = [0.5, 0.0]"},
        r"main\.velocity",
    ),
    "inconsistent-relative-velocity": (
        {"relative_velocity = [0.0, 0.1, 0.0]": "relative_velocity = [0.0, 0.2, 0.0]"},
        r"contact\.relative_velocity",
    ),
    "zero-duration": (
        {"duration = 30.0": "duration = 0.0"},
        r"maneuver\.duration",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scenarios_exit_2_naming_the_key(tmp_path, case):
    edits, key = BAD[case]
    text = edits if isinstance(edits, str) else _scenario_text(**edits)
    f = tmp_path / f"{case}.toml"
    f.write_text(text)
    for cmd in ("run", "check"):
        p = docking(cmd, str(f))
        assert p.returncode == 2, (cmd, p.stdout, p.stderr)
        no_traceback(p)
        assert re.search(key, p.stderr), (cmd, p.stderr)


def test_check_reports_several_errors_in_one_pass(tmp_path):
    text = _scenario_text(
        **{
            "[main]\nmass = 1000.0": "[main]\nmass = -1000.0",
            "velocity = [0.5, 0.0, 0.0]": "velocity = [0.5, 0.0]",
            "duration = 30.0": "duration = 0.0",
            "[latch]\n": "[latch]\nwhatever = 1\n",
        }
    )
    f = tmp_path / "many.toml"
    f.write_text(text)
    p = docking("check", str(f))
    assert p.returncode == 2
    for key in (r"main\.mass", r"main\.velocity", r"maneuver\.duration", r"latch\.whatever"):
        assert re.search(key, p.stderr), (key, p.stderr)


def test_usage_errors_exit_2():
    for args in (("bogus",), ("run",), ("run", "paper-example-1", "--format", "gif")):
        p = docking(*args)
        assert p.returncode == 2, args
        no_traceback(p)


def test_json_never_contains_nan_or_inf(tmp_path):
    f = tmp_path / "out.json"
    p = docking("run", "idss-3d", "--json", str(f))
    assert p.returncode == 0, p.stderr
    text = f.read_text()
    assert "NaN" not in text and "Infinity" not in text

    def finite(x):
        if isinstance(x, dict):
            return all(finite(v) for v in x.values())
        if isinstance(x, list):
            return all(finite(v) for v in x)
        return not isinstance(x, float) or math.isfinite(x)

    assert finite(json.loads(text))


def _documented_keys() -> dict[str, list[str]]:
    text = (ROOT / "docs" / "json-output.md").read_text()
    sections: dict[str, list[str]] = {}
    current = None
    for line in text.splitlines():
        if line.startswith("### "):
            current = line[4:].strip()
            sections[current] = []
        elif current and (m := re.match(r"\| `([A-Za-z0-9_]+)` \|", line)):
            sections[current].append(m.group(1))
    return sections


#: The section of docs/json-output.md with the keys only an impact contact adds.
IMPACT_SECTION = "contact (impact)"
#: The section only a compliant contact has (tests/test_compliant_io.py checks it).
CAPTURE_SECTION = "capture (compliant)"
#: The keys only an impedance mechanism adds (tests/test_mechanism_io.py checks them).
MECHANISM_SECTION = "maneuver (impedance)"


def test_json_schema_document_matches_the_output():
    p = docking("run", "paper-example-2", "--json", "-")
    d = json.loads(p.stdout)
    doc = _documented_keys()
    assert doc.pop(IMPACT_SECTION) and doc.pop(CAPTURE_SECTION) and doc.pop(MECHANISM_SECTION)
    assert doc["peaks"].pop() == "contact_force"  # a compliant contact's only
    assert list(doc) == list(d)
    for section, keys in doc.items():
        assert keys == list(d[section]), section
