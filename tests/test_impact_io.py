"""The scenario, CLI and report side of ``model = "impact"`` (issue 21): the
schema rows, which [contact] keys each model takes, the approach check, the
scenario -> docking.contact arguments and error names, the summary and sweep
reports, the bad-input corpus, and the built-in impact-bounce.

Tests marked ``needs_impact`` run the impact itself (docking/phases/impact.py);
the others need only the scenario layer."""

from __future__ import annotations

import copy
import importlib.util
import json
import math
import re
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from docking.io import report, schema
from docking.io.cli import main
from docking.io.scenario import (
    ContactSpec,
    Scenario,
    approach_velocity,
    builtin,
    builtin_dict,
    contact_key,
)
from docking.io.toml_writer import dumps_toml
from docking.model.validate import InputError
from tests.conftest import ROOT

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

needs_impact = pytest.mark.skipif(
    importlib.util.find_spec("docking.phases.impact") is None,
    reason="the impact model (docking/phases/impact.py) is not in this tree",
)

BAD = ROOT / "tests" / "data" / "bad"
CORPUS = tomllib.loads((BAD / "expected.toml").read_text())
IMPACT_CASES = sorted(k for k in CORPUS if k.startswith("impact-"))


def bounce() -> dict:
    return copy.deepcopy(builtin_dict("impact-bounce"))


def fields(d: dict) -> list[str]:
    return [e.field for e in Scenario.validate(d)]


# ------------------------------------------------------------------ the schema


def test_schema_rows_of_the_impact_keys():
    n, e, mu = (schema.FIELDS[k] for k in schema.IMPACT_KEYS)
    assert "impact" in schema.MODELS and schema.FIELDS["contact.model"].choices == schema.MODELS
    assert (n.kind, n.shape, n.frame, n.slot) == ("vector", (3,), "main axes", "normal")
    assert (e.kind, e.range.text, e.slot) == ("number", "[0, 1]", "restitution")
    assert (mu.kind, mu.range.text, mu.slot) == ("number", ">= 0", "friction")
    # the engine's slot -> key map names the generated functions' ports as scenario keys
    assert schema.SCENARIO_KEYS["normal"] == "contact.normal"
    assert schema.SCENARIO_KEYS["friction"] == "contact.friction"
    for f in (n, e, mu):
        assert f.default is None and not f.required  # required by the impact model only
        assert f.differentiable  # sensitivities with respect to e, mu and n


@pytest.mark.parametrize("value", [math.inf, np.inf, "inf"])
def test_friction_may_be_infinite(value):
    assert schema.FIELDS["contact.friction"].check(value) == math.inf


@pytest.mark.parametrize(
    ("key", "value", "pattern"),
    [
        ("contact.friction", math.nan, "must be finite"),
        ("contact.friction", -math.inf, "must be finite"),
        ("contact.friction", "Inf", "expected a number, got a string"),
        ("contact.friction", -1e-12, r"must be >= 0"),
        ("contact.restitution", math.inf, "must be finite"),
        ("contact.restitution", -0.01, r"must lie in \[0, 1\]"),
        ("contact.restitution", 1.0 + 1e-12, r"must lie in \[0, 1\]"),
        ("contact.normal", [0.0, 0.0, 0.0], "non-zero"),
        ("contact.normal", [1.0, math.nan, 0.0], "NaN"),
    ],
)
def test_bad_values_name_the_key(key, value, pattern):
    with pytest.raises(InputError, match=pattern) as err:
        schema.FIELDS[key].check(value)
    assert err.value.field == key


def test_range_bounds_are_accepted():
    for e in (0.0, 1.0):
        assert schema.FIELDS["contact.restitution"].check(e) == e
    assert schema.FIELDS["contact.friction"].check(0) == 0.0
    assert np.array_equal(schema.FIELDS["contact.normal"].check([0, 0, 1e-300]), [0, 0, 1e-300])


def test_docs_list_the_impact_keys_and_outputs():
    text = (ROOT / "docs" / "scenario.md").read_text()
    for key in schema.IMPACT_KEYS:
        assert f"| `{key}` |" in text
    for name in schema.IMPACT_COLUMNS:
        assert f"| `{name}` |" in text and name in schema.OUTPUTS
    assert report.column_unit("contact_friction_impulse") == "N s"
    assert report.column_unit("contact_friction_impulse.x") == "N s"
    assert report.column_unit("contact_energy_loss_friction") == "J"


# --------------------------------------------------- which keys each model takes


def test_the_builtin_is_valid_and_round_trips():
    sc = builtin("impact-bounce")
    assert sc.contact.model == "impact" and sc.maneuver is None
    assert sc.contact.restitution == 0.4 and sc.contact.friction == 0.3
    assert np.linalg.norm(sc.contact.normal) == pytest.approx(1.0, abs=1e-15)
    d = sc.to_dict()
    assert Scenario.from_dict(d).to_dict() == d
    assert tomllib.loads(dumps_toml(d)) == d


def test_a_rough_contact_round_trips_through_json_and_toml():
    d = bounce()
    d["contact"]["friction"] = math.inf  # TOML's inf
    sc = Scenario.from_dict(d)
    assert sc.contact.friction == math.inf
    out = sc.to_dict()
    assert out["contact"]["friction"] == "inf"  # JSON has no infinity
    json.dumps(out, allow_nan=False)
    assert Scenario.from_dict(out).contact.friction == math.inf
    assert Scenario.from_dict(tomllib.loads(dumps_toml(out))).contact.friction == math.inf


@pytest.mark.parametrize("key", schema.IMPACT_KEYS)
def test_the_impact_keys_are_required_with_it(key):
    d = bounce()
    del d["contact"][key.split(".")[1]]
    errors = Scenario.validate(d)
    assert [e.field for e in errors] == [key]
    assert "required with model 'impact'" in errors[0].reason


@pytest.mark.parametrize("key", schema.IMPACT_OUTPUTS)
def test_the_impact_outputs_are_not_inputs(key):
    d = bounce()
    d["contact"][key.split(".")[1]] = [0.0, 0.0, 0.0]
    errors = Scenario.validate(d)
    assert [e.field for e in errors] == [key]
    assert "not allowed with model 'impact'" in errors[0].reason
    assert "output" in errors[0].reason


@pytest.mark.parametrize("model", ["prescribed", "torque-free"])
def test_the_other_models_refuse_the_impact_keys(model):
    d = builtin_dict("paper-example-1")
    d["contact"]["model"] = model
    d["contact"].pop("relative_angular_velocity", None)
    d["contact"].update(normal=[0.0, 1.0, 0.0], restitution=0.5, friction=0.2)
    got = fields(d)
    for key in schema.IMPACT_KEYS:
        assert key in got, (model, got)
    reasons = [e.reason for e in Scenario.validate(d) if e.field in schema.IMPACT_KEYS]
    assert all("only with model 'impact'" in r for r in reasons)


def test_contact_only_impact_needs_no_prescription():
    d = bounce()
    assert "relative_velocity" not in d["contact"] and "maneuver" not in d
    assert fields(d) == []


def test_every_problem_at_once():
    d = bounce()
    d["contact"].update(normal=[0, 0, 0], restitution=2.0, friction=-1.0, colour="red")
    assert set(fields(d)) == {
        "contact.normal",
        "contact.restitution",
        "contact.friction",
        "contact.colour",
    }


def test_specs_check_the_same_rows():
    with pytest.raises(InputError) as err:
        ContactSpec(
            main_point=[1, 0, 0],
            rendezvous_point=[1, 0, 0],
            model="impact",
            normal=[0, 0, 0],
            restitution=-1.0,
            friction=math.nan,
        )
    got = [e.field for e in getattr(err.value, "errors", [err.value])]
    assert got == ["contact.normal", "contact.restitution", "contact.friction"]


# ---------------------------------------------------------------- the approach


def test_approach_velocity_is_the_contact_point_velocity():
    """u = (v + omega x C rho) - (V + Omega x r_M), written out for one case."""
    d = bounce()
    d["main"].update(velocity=[0.01, 0.0, 0.0], angular_velocity=[0.0, 0.0, 0.002])
    d["rendezvous"].update(
        velocity=[-0.05, 0.0, 0.0],
        angular_velocity=[0.001, 0.0, 0.0],
        attitude=[[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],  # 90 deg about X3
    )
    d["contact"].update(main_point=[2.0, 1.0, 0.0], rendezvous_point=[1.0, 0.0, 0.5])
    sc = Scenario.from_dict(d)
    r_m = np.array([0.0, 1.0, 0.5])  # C rho
    assert np.array_equal(sc.rendezvous.attitude @ [1.0, 0.0, 0.5], r_m)
    u_m = np.array([-0.05, 0.0, 0.0]) + np.array([0.0, -0.0005, 0.001])  # omega x r_m
    u_M = np.array([0.01, 0.0, 0.0]) + np.array([-0.002, 0.004, 0.0])  # Omega x r_M
    np.testing.assert_allclose(approach_velocity(sc), u_m - u_M, rtol=0, atol=1e-17)


@pytest.mark.parametrize("sign", [-1.0, 0.0])
def test_points_that_do_not_approach_are_refused_naming_the_normal(sign):
    d = bounce()
    if sign == 0.0:  # grazing: m slides along M's X1 with no rotation, n = X2, u.n = 0
        d["main"]["angular_velocity"] = [0.0, 0.0, 0.0]
        d["rendezvous"].update(velocity=[-0.08, 0.0, 0.0], angular_velocity=[0.0, 0.0, 0.0])
        d["contact"]["normal"] = [0.0, 1.0, 0.0]
    else:  # the normal reversed
        d["contact"]["normal"] = [-x for x in d["contact"]["normal"]]
    errors = Scenario.validate(d)
    assert [e.field for e in errors] == ["contact.normal"]
    assert re.search(r"the contact points separate \(u\.n = \S+ m/s >= 0\)", errors[0].reason)


def test_the_normal_is_normalised_for_the_check():
    d = bounce()
    d["contact"]["normal"] = (1e-6 * np.asarray(d["contact"]["normal"])).tolist()
    assert fields(d) == []


# ------------------------------------------------- the call into docking.contact


def test_contact_keys_of_the_api_arguments():
    assert contact_key("normal") == "contact.normal"
    assert contact_key("restitution") == "contact.restitution"
    assert contact_key("friction") == "contact.friction"
    assert contact_key("relative_velocity") == "contact.relative_velocity"
    assert contact_key("main_point") == "contact.main_point"
    assert contact_key("main.mass") == "main.mass"


def test_solve_contact_passes_the_impact_arguments_and_names_its_errors(monkeypatch):
    import docking.phases.contact as pc

    seen = {}

    def fake(main, rendezvous, **kw):
        seen.update(kw)
        raise InputError("normal", "the contact points separate (u.n = 0.1 >= 0)")

    monkeypatch.setattr(pc, "contact", fake)
    sc = builtin("impact-bounce")
    with pytest.raises(InputError) as err:
        sc.solve_contact()
    assert err.value.field == "contact.normal" and "separate" in err.value.reason
    assert seen["model"] == "impact"
    assert seen["restitution"] == 0.4 and seen["friction"] == 0.3
    np.testing.assert_array_equal(seen["normal"], sc.contact.normal)
    assert "relative_velocity" not in seen and "relative_angular_velocity" not in seen
    assert sc.contact_prescriptions() == (None, None)


# ------------------------------------------------------------ the summary table


def _fake_result(modes=("slip", "stick"), separating=True):
    sc = builtin("impact-bounce")
    n = np.asarray(sc.contact.normal)
    u_plus = 0.03 * n + np.array([0.0, 0.0, 0.001])
    c = SimpleNamespace(
        V0=np.array([1e-3, 2e-4, 0.0]),
        v0=np.array([-0.05, 0.02, -0.02]),
        Omega0=np.array([1e-5, -1.13e-3, 2e-5]),
        omega0=np.array([2e-3, -4e-3, 1.7e-3]),
        impulse=np.array([-1000.0, -150.0, 10.0]),
        torque=np.zeros(3),
        energy_loss=30.0,
        H0c=np.zeros(3),
        normal_impulse=1034.3,
        friction_impulse=np.array([40.0, -149.0, 10.0]),
        separation_velocity=u_plus,
        relative_velocity=u_plus,
        relative_angular_velocity=np.array([2e-3, -2.9e-3, 1.7e-3]),
        energy_loss_friction=6.96,
        modes=modes,
        separating=separating,
    )
    return SimpleNamespace(scenario=sc, contact=c, maneuver=None, latch=None)


def test_summary_prints_the_impact_with_units():
    from docking.io.summary import summary

    text = summary(_fake_result())
    rows = {
        "normal impulse on m, P_n": "N s",
        "friction impulse on M": "N s",
        "separation velocity, u+": "m/s",
        "relative velocity after, qdot_c": "m/s",
        "relative angular velocity after, nu0": "rad/s",
        "energy lost to friction": "J",
    }
    for label, unit in rows.items():
        assert re.search(rf"^  {re.escape(label)}\s+{re.escape(unit)}\s+\S", text, re.M), label
    assert re.search(r"friction modes\s+-\s+slip -> stick$", text, re.M)
    assert re.search(r"separating \(u\+\.n > 0\)\s+-\s+yes \(u\+\.n = 0\.03 m/s\)$", text, re.M)
    assert "restitution e = 0.4, friction mu = 0.3" in text
    text = summary(_fake_result(modes=(), separating=False))
    assert re.search(r"friction modes\s+-\s+none$", text, re.M) and "  no (u+.n" in text


def test_summary_of_the_other_models_is_unchanged():
    from docking.io.summary import summary
    from docking.phases.simulate import simulate

    text = summary(simulate("paper-example-1"))
    assert "normal impulse" not in text and "separating" not in text


# ------------------------------------------------- sweep summary: Wilson's interval


def test_wilson_interval_by_hand_and_by_scipy():
    # k = 7 of n = 40, z = 1.959963984540054 (z^2 = 3.841458820694124):
    # centre = (7/40 + z^2/80) / (1 + z^2/40) = 0.2034770204
    # half = z / (1 + z^2/40) * sqrt(0.175 * 0.825 / 40 + z^2/6400) = 0.1160228829
    lo, hi = report.wilson(7, 40)
    assert lo == pytest.approx(0.0874541374603592, rel=1e-12)
    assert hi == pytest.approx(0.3194999033178771, rel=1e-12)
    from scipy.stats import binomtest

    for k, n in ((0, 10), (1, 10), (7, 40), (500, 1000), (999, 1000), (1000, 1000)):
        ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
        assert report.wilson(k, n) == pytest.approx((ci.low, ci.high), rel=1e-9, abs=1e-15)


def test_lincov_outputs_of_an_impact_are_only_for_impacts():
    from docking.io.cli_studies import present_outputs as _present

    names = list(schema.OUTPUTS)
    assert not set(schema.IMPACT_COLUMNS) & set(_present("paper-example-1", names))


# ------------------------------------------------------------- bad-input corpus


def test_the_corpus_has_every_impact_case():
    assert set(IMPACT_CASES) == {
        "impact-zero-normal",
        "impact-restitution-above-one",
        "impact-negative-friction",
        "impact-nan-friction",
        "impact-not-approaching",
        "impact-relative-velocity",
        "impact-unknown-key",
    }


@pytest.mark.parametrize("kind", IMPACT_CASES)
def test_a_bad_impact_file_is_one_line_naming_the_key(capsys, monkeypatch, kind):
    case = CORPUS[kind]
    monkeypatch.chdir(BAD)
    (pattern,) = case["expect"]
    key = pattern.split(":")[0].replace("\\", "")
    assert main(["run", case["file"]]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {key}: "), err
    assert re.search(pattern, err[0])
    assert main(["check", case["file"]]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith(f"{key}: ") and err[1] == f"{case['file']}: 1 problem(s)", err


def test_plot_and_csv_of_an_impact_alone_are_refused_cleanly(capsys, tmp_path):
    for opt in ("--plot", "--csv"):
        assert main(["run", "impact-bounce", opt, str(tmp_path)]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"error: {opt}: the scenario has no [maneuver]"), err


def test_make_demo_runs_the_impact():
    text = (ROOT / "Makefile").read_text()
    assert re.search(r"docking run impact-bounce", text)


# ---------------------------------------------------------- with the impact model


@needs_impact
def test_run_impact_bounce_slips_sticks_and_separates():
    from docking.phases.simulate import simulate

    res = simulate("impact-bounce")
    c = res.contact
    assert tuple(c.modes) == ("slip", "stick")
    assert c.separating is True or c.separating == np.True_
    n = np.asarray(res.scenario.contact.normal)
    assert float(np.dot(c.separation_velocity, n)) > 0
    assert c.normal_impulse > 0 and c.energy_loss_friction > 0
    assert res.maneuver is None and res.latch is None


@needs_impact
def test_cli_run_impact_bounce_and_its_json(capsys):
    assert main(["run", "impact-bounce"]) == 0
    out = capsys.readouterr().out
    for label in ("normal impulse on m, P_n", "friction modes", "separating (u+.n > 0)"):
        assert label in out
    assert main(["run", "impact-bounce", "--json", "-"]) == 0
    d = json.loads(capsys.readouterr().out)
    from tests.test_cli import IMPACT_SECTION, _documented_keys

    doc = _documented_keys()
    assert set(d["contact"]) == set(doc["contact"]) | set(doc[IMPACT_SECTION])
    assert d["contact"]["modes"] == ["slip", "stick"]
    assert d["contact"]["separating"] is True
    assert d["meta"]["scenario"]["contact"]["model"] == "impact"


@needs_impact
def test_a_maneuver_after_an_impact_starts_from_its_state():
    d = bounce()
    d["maneuver"] = {"duration": 60.0, "translation": "from-contact", "rotation": "from-contact"}
    sc = Scenario.from_dict(d)
    res = sc.solve_contact()
    start = sc.motion().at_start()
    np.testing.assert_allclose(start["sdot"], res.relative_velocity, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(start["nu"], res.relative_angular_velocity, rtol=1e-12, atol=1e-15)
    d["maneuver"]["translation"] = "minimum-jerk"  # starts at rest: not the impact's state
    d["latch"] = {"main_point": d["contact"]["main_point"]}
    assert "maneuver.translation" in fields(d)


@needs_impact
def test_sweep_records_and_the_separating_fraction(tmp_path, capsys):
    text = (
        (ROOT / "docking" / "scenarios" / "impact-bounce.toml").read_text()
        + '\n[dispersions]\n"rendezvous.velocity" = { distribution = "normal", sigma = 0.005 }\n'
    )
    path = tmp_path / "bounce-sweep.toml"
    path.write_text(text)
    out = tmp_path / "r.csv"
    # the CLI's entry point in this process: the records and the printed
    # fraction are what is tested, not the process
    code = main(["sweep", str(path), "-n", "64", "--workers", "1", "--out", str(out)])
    printed = capsys.readouterr()
    assert code == 0, printed.err
    m = re.search(r"^separating: (\d+)/64 = .* \(Wilson 95 %: ", printed.out, re.M)
    assert m, printed.out
    from docking.studies import sweep as sw

    cols = sw.read_records(out)
    for name in schema.IMPACT_COLUMNS:
        assert name in cols, name
    assert int(m.group(1)) == int(np.count_nonzero(np.asarray(cols["contact_separating"]) > 0))
