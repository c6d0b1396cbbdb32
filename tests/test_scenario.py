"""Scenario schema: loading, built-ins, and every input error naming its dotted key."""

from __future__ import annotations

import copy
import dataclasses
import json

import casadi as ca
import numpy as np
import pytest

import docking
from docking import InputError
from docking.io.scenario import (
    BUILTINS,
    ManeuverSpec,
    Scenario,
    ScenarioError,
    builtin,
    builtin_description,
    builtin_dict,
    builtin_names,
    load_scenario,
)
from docking.phases.simulate import simulate


def _fields(d) -> list[str]:
    return [e.field for e in Scenario.validate(d)]


def _raises(d, field: str) -> ScenarioError:
    with pytest.raises(ScenarioError) as err:
        Scenario.from_dict(d)
    assert field in [e.field for e in err.value.errors], err.value
    assert field in str(err.value)
    return err.value


@pytest.fixture
def ex1() -> dict:
    return builtin_dict("paper-example-1")


def test_builtins_are_valid_and_described():
    assert set(builtin_names()) == {
        "paper-example-1",
        "paper-example-2",
        "idss-3d",
        "torque-free-capture",
        "impact-bounce",
        "probe-drogue",
        "soft-capture",
    }
    for name in builtin_names():
        assert Scenario.validate(builtin_dict(name)) == []
        assert builtin(name).name == name
        desc = builtin_description(name)
        assert isinstance(desc, str) and "\n" not in desc and desc == BUILTINS[name]
    with pytest.raises(InputError) as err:
        builtin("paper-example-3")
    assert "paper-example-1" in str(err.value)


def test_public_exports():
    for name in (
        "Scenario",
        "load_scenario",
        "simulate",
        "SimulationResult",
        "ScenarioError",
        "ControlForce",
    ):
        assert hasattr(docking, name), name


def test_load_scenario_from_toml(tmp_path, ex1):
    import tomli_w

    path = tmp_path / "mine.toml"
    path.write_bytes(tomli_w.dumps(ex1).encode())
    sc = load_scenario(path)
    assert sc.name == "mine"
    a, b = simulate(sc).to_dict(), simulate("paper-example-1").to_dict()
    assert a.pop("meta")["scenario"] == b.pop("meta")["scenario"]  # the names differ
    assert json.dumps(a) == json.dumps(b)
    c = simulate(str(path)).to_dict()
    assert c.pop("meta")["name"] == "mine"
    assert c == a
    bad = tmp_path / "bad.toml"
    bad.write_text("[main]\nmass = \n")
    with pytest.raises(InputError) as err:
        load_scenario(bad)
    assert "bad.toml" in str(err.value)
    with pytest.raises(InputError):
        load_scenario(tmp_path / "missing.toml")


def test_unknown_keys(ex1):
    d = copy.deepcopy(ex1)
    d["rendezvous"]["inertai"] = d["rendezvous"].pop("inertia")
    d["mian"] = {}
    d["maneuver"]["speed"] = 1.0
    errs = _fields(d)
    assert "rendezvous.inertai" in errs and "mian" in errs and "maneuver.speed" in errs
    assert "rendezvous.inertia" in errs  # and the real key is then missing


def test_missing_keys(ex1):
    for path in (
        ("main", "mass"),
        ("contact", "main_point"),
        ("maneuver", "duration"),
        ("latch", "main_point"),
        ("rendezvous", "inertia"),
    ):
        d = copy.deepcopy(ex1)
        del d[path[0]][path[1]]
        _raises(d, ".".join(path))
    d = copy.deepcopy(ex1)
    del d["contact"]
    _raises(d, "contact")
    d = copy.deepcopy(ex1)
    d["maneuver"]["force"] = [{"lever_arm": [0, 1, 0], "direction": [1, 0, 0]}]
    _raises(d, "maneuver.force[0].axis")


@pytest.mark.parametrize(
    ("path", "value"),
    [
        (("rendezvous", "inertia"), [[1, 0], [0, 1]]),
        (("main", "velocity"), [0.5, 0.0]),
        (("main", "mass"), -1.0),
        (("main", "mass"), True),
        (("main", "mass"), "heavy"),
        (("main", "inertia"), [[1, 0, 0], [0, 1, 0], [0, 0, -1]]),
        (("main", "inertia"), [[1, 0, 0], [0, 1, 0], [0, 0, 3]]),  # triangle inequality
        (("main", "inertia"), [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]),  # not symmetric
        (("rendezvous", "attitude"), [[1, 0, 0], [0, 1, 0], [0, 0, 1.1]]),
        (("rendezvous", "attitude"), [[1, 0, 0], [0, 1, 0], [0, 0, -1]]),
        (("rendezvous", "angular_velocity"), [0, 0, float("nan")]),
        (("contact", "model"), "sticky"),
        (("contact", "rendezvous_point"), [1, 2, float("inf")]),
        (("maneuver", "translation"), "linear"),
        (("maneuver", "rotation"), 3),
        (("maneuver", "samples"), 1),
        (("maneuver", "samples"), 20.5),
        (("maneuver", "rtol"), 0.0),
        (("maneuver", "rtol"), 0.5),
        (("maneuver", "gravity"), [0, 0]),
        (("latch", "relative_attitude"), [[0, 1, 0], [1, 0, 0], [0, 0, 1]]),
    ],
)
def test_bad_values_name_the_key(ex1, path, value):
    d = copy.deepcopy(ex1)
    d[path[0]][path[1]] = value
    _raises(d, ".".join(path))


@pytest.mark.parametrize("duration", [0.0, -30.0])
def test_duration_must_be_positive(ex1, duration):
    d = copy.deepcopy(ex1)
    d["maneuver"]["duration"] = duration
    err = _raises(d, "maneuver.duration")
    assert "positive" in str(err)


def test_all_errors_in_one_pass(ex1):
    d = copy.deepcopy(ex1)
    d["main"]["mass"] = 0.0
    d["rendezvous"]["inertia"] = [[1, 0], [0, 1]]
    d["maneuver"]["duration"] = -1.0
    d["latch"]["colour"] = "red"
    errs = Scenario.validate(d)
    assert {e.field for e in errs} == {
        "main.mass",
        "rendezvous.inertia",
        "maneuver.duration",
        "latch.colour",
    }
    with pytest.raises(ScenarioError) as err:
        Scenario.from_dict(d)
    assert len(err.value.errors) == 4 and "4 problems" in str(err.value)
    assert isinstance(err.value, InputError) and isinstance(err.value, ValueError)


def test_inconsistent_contact_prescriptions_name_both_values(ex1):
    d = copy.deepcopy(ex1)
    d["contact"]["relative_velocity"] = [0.0, 0.2, 0.0]
    d["contact"]["relative_angular_velocity"] = [0.0, 0.0, 0.01]
    err = _raises(d, "contact.relative_velocity")
    assert "contact.relative_angular_velocity" in [e.field for e in err.errors]
    text = str(err)
    assert "[0.0, 0.2, 0.0]" in text and "0.1" in text  # given and implied
    assert "[0.0, 0.0, 0.01]" in text
    # Within 1e-9 is consistent
    d["contact"]["relative_velocity"] = [0.0, 0.1 + 5e-10, 0.0]
    d["contact"]["relative_angular_velocity"] = [0.0, 0.0, 0.0]
    assert Scenario.validate(d) == []


def test_held_profiles_cannot_reach_a_different_end(ex1):
    d = copy.deepcopy(ex1)
    d["maneuver"]["translation"] = "none"
    d["maneuver"]["rotation"] = "none"
    d["latch"]["relative_attitude"] = {"axis": [0, 0, 1], "angle": 0.1}
    d["contact"].pop("relative_velocity")
    errs = _fields(d)
    assert "latch.port_position" in errs and "latch.relative_attitude" in errs


def test_port_path_must_start_at_contact_point():
    sc = builtin("paper-example-1")
    mv = dataclasses.replace(sc.maneuver, translation=lambda t: ca.vertcat(1.0, -1.5 + 0.1 * t, 0))
    bad = dataclasses.replace(
        sc, maneuver=mv, contact=dataclasses.replace(sc.contact, relative_velocity=None)
    )
    with pytest.raises(InputError) as err:
        simulate(bad)
    assert err.value.field == "maneuver.translation"
    assert "does not start at the contact point" in str(err.value)
    # the same path shifted to start at the contact point is accepted
    mv = dataclasses.replace(sc.maneuver, translation=lambda t: ca.vertcat(1.0, -2.0 + 0.1 * t, 0))
    good = dataclasses.replace(sc, maneuver=mv)
    assert np.allclose(simulate(good).latch.impulse, simulate(sc).latch.impulse, atol=1e-9)


def test_contact_only(ex1):
    d = {k: ex1[k] for k in ("main", "rendezvous", "contact")}
    res = simulate(Scenario.from_dict(d))
    assert set(res.to_dict()) == {"contact", "peaks", "limits", "meta"}
    direct = docking.contact(
        res.scenario.main,
        res.scenario.rendezvous,
        main_point=[1, -2, 0],
        rendezvous_point=[1, 2, 0],
        relative_velocity=[0, 0.1, 0],
        relative_angular_velocity=[0, 0, 0],
    )
    out = res.to_dict()["contact"]
    assert {k: out[k] for k in direct.to_dict()} == direct.to_dict()
    for key in ("relative_velocity", "relative_angular_velocity"):
        e = copy.deepcopy(d)
        del e["contact"][key]
        _raises(e, f"contact.{key}")


def test_latch_needs_a_maneuver(ex1):
    d = copy.deepcopy(ex1)
    del d["maneuver"]
    _raises(d, "latch")


def test_maneuver_without_latch(ex1):
    d = copy.deepcopy(ex1)
    del d["latch"]
    d["maneuver"]["translation"] = "none"
    d["contact"]["relative_velocity"] = [0, 0, 0]
    res = simulate(Scenario.from_dict(d))
    assert set(res.to_dict()) == {"contact", "maneuver", "peaks", "limits", "meta"}


def test_torque_free_contact_and_the_maneuver(ex1):
    d = copy.deepcopy(ex1)
    d["contact"]["model"] = "torque-free"
    errs = _fields(d)
    assert "contact.relative_angular_velocity" in errs  # not allowed with torque-free
    del d["contact"]["relative_angular_velocity"]
    # Zero contact torque leaves m spinning relative to M, but the maneuver
    # prescribes no relative rotation at 0+: the appendix's consistency condition.
    err = _raises(d, "maneuver.rotation")
    assert "omega0 - Omega0" in str(err)


def test_inertia_table_and_axis_angle_forms(ex1):
    d = copy.deepcopy(ex1)
    d["main"]["inertia"] = {"moments": [1200.0, 1200.0, 2000.0]}
    d["rendezvous"]["attitude"] = {"axis": [0, 0, 1], "angle": 0.0}
    assert Scenario.validate(d) == []
    d["main"]["inertia"] = {"moments": [1200.0, 1200.0, 2000.0], "products": [10.0, 0, 0]}
    _raises(d, "main.inertia.convention")
    d["main"]["inertia"]["convention"] = "integral"
    sc = Scenario.from_dict(d)
    assert sc.main.inertia[0, 1] == -10.0  # the tensor holds minus the product of inertia
    d["rendezvous"]["attitude"] = {"axis": [0, 0, 0], "angle": 1.0}
    _raises(d, "rendezvous.attitude.axis")


def test_python_api_specs_validate():
    sc = builtin("paper-example-1")
    with pytest.raises(InputError) as err:
        dataclasses.replace(sc.maneuver, duration=0.0)
    assert err.value.field == "maneuver.duration"
    with pytest.raises(InputError) as err:
        ManeuverSpec(duration=1.0, translation="zig-zag")
    assert err.value.field == "maneuver.translation"
    with pytest.raises(InputError) as err:
        ManeuverSpec(duration=1.0, method="euler")
    assert err.value.field == "maneuver.method"
    with pytest.raises(InputError) as err:
        ManeuverSpec(duration=1.0, forces=[1, 2])
    assert err.value.field == "maneuver.force[0]"


def test_control_force_errors(ex1):
    d = copy.deepcopy(ex1)
    d["maneuver"]["force"] = [
        {"lever_arm": [0, 1, 0], "direction": [0, 0, 0], "axis": [0, 0, 1]},
        {"lever_arm": [0, 1], "direction": [1, 0, 0], "axis": [0, 0, 1], "k_rate": "high"},
    ]
    errs = _fields(d)
    assert {
        "maneuver.force[0].direction",
        "maneuver.force[1].lever_arm",
        "maneuver.force[1].k_rate",
    } <= set(errs)
