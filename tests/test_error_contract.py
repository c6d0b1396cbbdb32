"""One error contract across entry points (issue 25, item 5): for the same bad
scenario, sensitivity and lincov raise the InputError simulate raises, naming
the same key (not a RuntimeError, exit 1)."""

from __future__ import annotations

import pytest

import docking
from docking.io.scenario import builtin_dict

DISP = {"main.mass": {"distribution": "normal", "sigma": 100.0}}


@pytest.mark.parametrize(
    ("section", "key", "value"),
    [("maneuver", "duration", 1e7), ("maneuver", "gravity", [1e300, 0.0, 0.0])],
)
def test_the_same_named_error_from_every_entry_point(section, key, value):
    d = builtin_dict("idss-3d")
    d[section][key] = value
    sc = docking.Scenario.from_dict(d)
    with pytest.raises(docking.InputError) as want:
        docking.simulate(sc)
    assert want.value.field == f"{section}.{key}"
    with pytest.raises(docking.InputError) as got:
        docking.sensitivity(sc, ["latch.V_T"], ["main.mass"])
    assert got.value.field == want.value.field
    with pytest.raises(docking.InputError) as got:
        docking.lincov(sc, ["latch.V_T"], dispersions=DISP)
    assert got.value.field == want.value.field


@pytest.mark.parametrize(
    ("name", "section", "key"),
    [("paper-example-1", "latch", "main_point"), ("idss-3d", "port", "point")],
)
def test_a_non_finite_peak_is_an_error_naming_the_input(name, section, key, tmp_path, capsys):
    import tomli_w

    from docking.io.cli import main

    d = builtin_dict(name)
    d.setdefault(section, {})[key] = [1e300, 0.0, 0.0]
    path = tmp_path / "huge.toml"
    path.write_bytes(tomli_w.dumps(d).encode())
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{section}.{key}" in err and "floating-point range" in err
    # one line of error (a "docking: ..." notice of an earlier in-process run aside)
    lines = [ln for ln in err.strip().splitlines() if not ln.startswith("docking: ")]
    assert len(lines) == 1 and "Warning" not in err
    assert main(["run", str(path), "--json", "-"]) == 2
