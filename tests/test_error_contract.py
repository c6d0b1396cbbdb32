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
