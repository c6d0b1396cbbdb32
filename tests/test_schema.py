"""The scenario schema (docking.io.schema): one row per key, each row's rule
enforced by both the Spec classes and the dict parser, the engine slots it
names holding that key's value, and docs/scenario.md printed from it."""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path

import numpy as np
import pytest

import docking
from docking import InputError
from docking.engine import api as engine
from docking.io import report, schema
from docking.io.scenario import (
    ContactSpec,
    LatchSpec,
    ManeuverSpec,
    PortSpec,
    Scenario,
    builtin,
    builtin_dict,
    builtin_names,
)
from docking.studies import sensitivities as sn
from docking.studies import sweep as sw
from tests.conftest import ROOT

FORCE = "maneuver.force[]"
#: The arrays of tables and the sub-tables of a section: (section, key) -> row prefix.
NESTED = {
    ("maneuver", "force"): FORCE,
    ("contact", "probe"): "contact.probe[]",
    ("contact", "guide"): "contact.guide[]",
    ("contact", "capture"): "contact.capture",
    ("maneuver", "mechanism"): "maneuver.mechanism",
}


def leaf_keys(d: dict) -> set[str]:
    """The dotted keys of a scenario dict, a force's as ``maneuver.force[].<name>``
    (a probe's, a guide's alike; the capture's ``contact.capture.<name>``).

    A key ends where its value is no longer a table of keys: an inertia, an
    attitude or a profile given as a table is one key."""
    out = set()
    for sec, table in d.items():
        if sec == "dispersions":
            continue
        for k, val in table.items():
            prefix = NESTED.get((sec, k))
            if prefix is None:
                out.add(f"{sec}.{k}")
            elif prefix.endswith("[]"):
                out |= {f"{prefix}.{name}" for f in val for name in f}
            else:
                out |= {f"{prefix}.{name}" for name in val}
    return out


def table_of(d: dict, section: str) -> dict:
    """The table of a scenario dict that holds the rows of ``section`` (an
    array's first table)."""
    for (sec, k), prefix in NESTED.items():
        if prefix == section:
            val = d[sec][k]
            return val[0] if prefix.endswith("[]") else val
    return d[section]


def maximal() -> dict:
    """A valid scenario dict that gives every key: idss-3d with the optional
    keys added, each consistent with the rest (the contact prescriptions are
    the maneuver's at t = 0+)."""
    d = builtin_dict("idss-3d")
    sc = Scenario.from_dict(d)
    qdot_c, nu0 = sc.contact_prescriptions()
    d["contact"].update(
        model="prescribed",
        relative_velocity=qdot_c.tolist(),
        relative_angular_velocity=nu0.tolist(),
    )
    d["rendezvous"].setdefault("attitude", np.eye(3).tolist())
    d["maneuver"].update(gravity=[0.0, 0.0, 0.0], samples=51, rtol=1e-9, method="erk")
    d["maneuver"]["force"] = [
        {
            "lever_arm": [0.0, 2.0, 0.0],
            "direction": [1.0, 0.0, 0.0],
            "axis": [0.0, 0.0, 1.0],
            "k_attitude": 0.0,
            "k_rate": 0.0,
            "body": "main",
        }
    ]
    d["port"] = {"point": d["latch"]["main_point"], "attitude": np.eye(3).tolist()}
    d["limits"] = {k: 1e9 for k, row in report.LOADS.items() if row[2] != "capture"}
    return d


def maximal_impact() -> dict:
    """A valid impact scenario (the built-in impact-bounce): it gives the keys
    only ``model = "impact"`` takes, which no other model allows."""
    d = builtin_dict("impact-bounce")
    assert set(schema.IMPACT_KEYS) <= leaf_keys(d)
    return d


def maximal_compliant() -> dict:
    """A valid compliant scenario (the built-in probe-drogue, its damping given
    as c and friction_velocity set): the keys only ``model = "compliant"`` takes."""
    d = builtin_dict("probe-drogue")
    del d["contact"]["restitution"]
    d["contact"].update(damping=2.0e3, friction_velocity=1e-3)
    return d


#: The rows that only a compliant scenario gives.
COMPLIANT_ROWS = {
    k
    for k in schema.FIELDS
    if k.startswith(("contact.probe", "contact.guide", "contact.capture", "limits.contact_force"))
    or k in schema.COMPLIANT_KEYS
    or k == "rendezvous.position"
}


#: The rows that only an impedance mechanism gives (the built-in soft-capture).
MECHANISM_ROWS = {k for k in schema.FIELDS if k.startswith("maneuver.mechanism.")}


def maximal_for(key: str) -> dict:
    """The maximal scenario that gives ``key``."""
    if key in MECHANISM_ROWS:
        return builtin_dict("soft-capture")
    if key in COMPLIANT_ROWS:
        return maximal_compliant()
    return maximal_impact() if key in schema.IMPACT_KEYS else maximal()


def test_maximal_scenario_is_valid_and_gives_every_row_once():
    d, di, dc = maximal(), maximal_impact(), maximal_compliant()
    assert Scenario.validate(d) == [] and Scenario.validate(di) == []
    assert Scenario.validate(dc) == []
    dm = builtin_dict("soft-capture")
    assert leaf_keys(d) == set(schema.FIELDS) - set(schema.IMPACT_KEYS) - COMPLIANT_ROWS - (
        MECHANISM_ROWS
    )
    assert COMPLIANT_ROWS <= leaf_keys(dc) and MECHANISM_ROWS <= leaf_keys(dm)
    assert leaf_keys(d) | leaf_keys(di) | leaf_keys(dc) | leaf_keys(dm) == set(schema.FIELDS)
    assert len(schema.FIELDS) == len(schema.FIELDS_LIST)  # no key twice


def test_every_key_of_the_builtins_has_a_row():
    for name in builtin_names():
        assert leaf_keys(builtin_dict(name)) <= set(schema.FIELDS), name


@pytest.mark.parametrize("key", sorted(schema.FIELDS))
def test_a_key_without_a_row_is_unknown(key):
    """The parser accepts exactly the rows: a name next to a row's is refused,
    and the message lists the row's name among the allowed keys."""
    d = maximal_for(key)
    section, name = key.rsplit(".", 1)
    table = table_of(d, section)
    table[name + "_x"] = table[name]
    where = section.replace("[]", "[0]")
    errors = [e for e in Scenario.validate(d) if e.field == f"{where}.{name}_x"]
    assert len(errors) == 1 and "unknown key" in errors[0].reason
    assert re.search(rf"\b{name}\b", errors[0].reason)


@pytest.mark.parametrize("key", sorted(k for k, f in schema.FIELDS.items() if f.required))
def test_a_required_row_is_required(key):
    d = maximal_for(key)
    section, name = key.rsplit(".", 1)
    table = table_of(d, section)
    del table[name]
    where = key.replace("[]", "[0]")
    assert where in [e.field for e in Scenario.validate(d)]


def _outside(f: schema.Field) -> list:
    """Values just outside a row's range (and a wrong kind for a choice)."""
    if f.choices:
        return ["no-such-" + f.choices[0], 3]
    r = f.range
    out = []
    if r.low > -math.inf:
        below = r.low / 10 if r.low > 0 else r.low - 1e-9  # [0, ...]: just below zero
        out += [r.low] if r.open_low else [r.low - 1 if f.kind == "integer" else below]
        out += [-1 if f.kind == "integer" else -1.0]
    if r.high < math.inf:
        out += [r.high + 1 if f.kind == "integer" else r.high * 2]
        out += [r.high] if r.open_high else []
    return out


RANGED = sorted(k for k, f in schema.FIELDS.items() if f.range is not None or f.choices)


@pytest.mark.parametrize("key", RANGED)
def test_every_range_is_enforced_naming_the_key(key):
    f = schema.FIELDS[key]
    values = _outside(f)
    assert values
    for bad in values:
        d = maximal_for(key)
        section, name = key.rsplit(".", 1)
        table = table_of(d, section)
        table[name] = bad
        fields = [e.field for e in Scenario.validate(d)]
        assert key.replace("[]", "[0]") in fields, (bad, fields)


@pytest.mark.parametrize("key", RANGED)
def test_the_range_bounds_that_belong_to_it_are_accepted(key):
    f = schema.FIELDS[key]
    if f.choices:
        inside = list(f.choices)
    else:
        r = f.range
        inside = [r.high] if r.high < math.inf and not r.open_high else []
        if not r.open_low:
            inside.append(r.low)
    for good in inside:
        if f.shape:  # a vector row's range holds for each entry
            assert np.array_equal(f.check([good] * f.shape[0]), [good] * f.shape[0])
        else:
            assert f.check(good) == good


SPECS = {"contact": ContactSpec, "maneuver": ManeuverSpec, "latch": LatchSpec, "port": PortSpec}


@pytest.mark.parametrize(
    "key", [k for k in RANGED if k.split(".")[0] in SPECS and k.count(".") == 1]
)
def test_the_specs_enforce_the_same_ranges(key):
    """From Python (no dict parser) the Spec classes give the same error."""
    sc = builtin("idss-3d")
    section, name = key.split(".")
    base = {
        "contact": dict(main_point=sc.contact.main_point, rendezvous_point=[1.0, 0, 0]),
        "maneuver": dict(duration=10.0),
        "latch": dict(main_point=[1.0, 0, 0]),
        "port": {},
    }[section]
    for bad in _outside(schema.FIELDS[key]):
        with pytest.raises(InputError) as err:
            SPECS[section](**{**base, name: bad})
        assert key in [e.field for e in getattr(err.value, "errors", [err.value])]


def test_specs_report_every_bad_field_at_once():
    with pytest.raises(InputError) as err:
        ManeuverSpec(duration=-1.0, samples=1, rtol=1.0, method="rk4")
    fields = [e.field for e in err.value.errors]
    assert fields == ["maneuver.duration", "maneuver.samples", "maneuver.rtol", "maneuver.method"]


def test_rtol_range_spot_values():
    """Written out here, not read from the table: [1e-15, 1e-3], closed."""
    for rtol, ok in ((1e-15, True), (1e-3, True), (1e-16, False), (2e-3, False)):
        d = builtin_dict("paper-example-1")
        d["maneuver"]["rtol"] = rtol
        assert ("maneuver.rtol" in [e.field for e in Scenario.validate(d)]) is not ok
    with pytest.raises(InputError, match=r"rtol.*\[1e-15, 1e-3\]"):
        sn.sensitivity_rtol("paper-example-1", 1e-2)


def test_the_rtol_range_is_written_once():
    hits = [
        p.relative_to(ROOT)
        for p in (ROOT / "docking").rglob("*.py")
        if re.search(r"1e-15(?!\d)", p.read_text()) and "_generated" not in p.parts
    ]
    assert hits == [Path("docking/io/schema.py")]


def _value(sc: Scenario, key: str) -> np.ndarray:
    section, name = key.split(".")
    owner = {
        "main": sc.main,
        "rendezvous": sc.rendezvous,
        "contact": sc.contact,
        "maneuver": sc.maneuver,
        "latch": sc.latch,
    }[section]
    return np.asarray(getattr(owner, name), dtype=float)


@pytest.mark.parametrize("maneuver", [True, False])
def test_each_engine_slot_holds_its_keys_value(maneuver):
    """The slot a row names is where the engine's parameter vector p carries
    that key's value (packed by docking.engine, not by the schema)."""
    d = maximal()
    if not maneuver:
        for k in ("maneuver", "latch", "port", "limits"):
            del d[k]
    sc = Scenario.from_dict(d)
    st = engine.structure(sc)
    p = engine.pack(sc, st)
    layout = {s.name: s for s in engine.layout(st)}
    seen = 0
    for f in schema.FIELDS_LIST:
        if f.slot is None or f.slot not in layout:
            continue
        s = layout[f.slot]
        got = np.asarray(p[s.start : s.start + int(np.prod(s.shape, dtype=int))]).ravel()
        want = _value(sc, f.key)
        # matrices may be packed row- or column-major (CasADi is column-major)
        assert np.array_equal(got, want.ravel()) or np.array_equal(got, want.ravel(order="F"))
        assert s.key == f.key
        seen += 1
    assert seen >= (14 if maneuver else 13)


def test_derived_maps():
    # the engine's slot -> key map and the sensitivity inputs are the table's
    assert engine.SCENARIO_KEYS == {f.slot: f.key for f in schema.FIELDS_LIST if f.slot}
    assert set(sn.INPUTS) | {f"{FORCE}.{k}" for k in sn.FORCE_INPUTS} == {
        k for k, f in schema.FIELDS.items() if f.differentiable
    }
    assert sn.FORCE_INPUTS == {"k_attitude": "N/rad", "k_rate": "N s/rad", "lever_arm": "m"}
    sc = builtin("idss-3d")
    for key in sn.input_keys(sc):
        assert sn.INPUTS[key] == schema.FIELDS[key].unit


def test_units_of_sweep_columns():
    """Spot values written out here (SI), then every output column."""
    spot = {
        "rendezvous.velocity.x": "m/s",
        "main.mass": "kg",
        "main.inertia.moments.y": "kg m^2",
        "rendezvous.attitude.rotation.x": "rad",
        "maneuver.duration": "s",
        "latch_impulse": "N s",
        "latch_impulse.x": "N s",
        "final_rate": "rad/s",
        "sample": "-",
    }
    assert {k: report.column_unit(k) for k in spot} == spot
    for name, text in sw.OUTPUTS.items():
        assert text.endswith(f"[{report.column_unit(name)}]")


def test_docs_scenario_md_is_in_step():
    text = (ROOT / "docs" / "scenario.md").read_text()
    assert text == schema.markdown(), "run: python -m docking.io.schema docs/scenario.md"
    for key in schema.FIELDS:
        assert f"| `{key}` |" in text


def test_cli_help_prints_the_schema_range(capsys):
    from docking.io.cli import main

    assert main(["sensitivity", "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert f"in {schema.RTOL_RANGE.text}" in out
    assert main(["check", "--help"]) == 0
    lines = {ln.split()[0]: ln.split()[1:] for ln in capsys.readouterr().out.splitlines()[1:] if ln}
    for key, f in schema.FIELDS.items():
        assert lines[key][0] == f.unit.split()[0], key
    assert " ".join(lines["maneuver.rtol"][2:]) == "[1e-15, 1e-3]"


def test_public_names_unchanged():
    for name in ("Scenario", "ScenarioError", "ContactSpec", "ManeuverSpec", "LatchSpec"):
        assert getattr(docking, name) is getattr(docking.io.scenario, name)
    d = copy.deepcopy(maximal())
    assert (
        Scenario.from_dict(Scenario.from_dict(d).to_dict()).to_dict()
        == Scenario.from_dict(d).to_dict()
    )
