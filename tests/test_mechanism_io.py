"""What a user sees of the impedance mechanism (issue 23): the
``[maneuver.mechanism]`` keys (schema rows, documentation, checks naming the
key, the bad-file corpus through the CLI, the TOML round trip), the built-in
soft-capture, the tracking peaks, summary rows and CSV columns, the
tracking-error and comparison figures (text inside the figure).

Some run the physics (docking/phases/mechanism.py); the others feed the
report and the figures a maneuver built here, so that what they print is
checked against numbers this file chose.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import re
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from docking.io import report, schema
from docking.io.cli import main
from docking.io.scenario import (
    ManeuverSpec,
    MechanismSpec,
    Scenario,
    builtin,
    builtin_dict,
    builtin_path,
)
from docking.io.toml_writer import dumps_toml
from docking.model.validate import InputError
from docking.phases.simulate import simulate
from tests.conftest import ROOT

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

KEYS = ("maneuver.mechanism.stiffness", "maneuver.mechanism.damping")
BAD = ROOT / "tests" / "data" / "bad"
CORPUS = tomllib.loads((BAD / "expected.toml").read_text())
MECHANISM_CASES = sorted(k for k in CORPUS if k.startswith("mechanism-"))
GOOD = [5.0e3, 5.0e3, 5.0e3, 2.0e4, 2.0e4, 2.0e4]


def soft() -> dict:
    return copy.deepcopy(builtin_dict("soft-capture"))


def fields(d: dict) -> list[str]:
    return [e.field for e in Scenario.validate(d)]


# ------------------------------------------------------------------ the schema


def test_schema_rows_of_the_mechanism_keys():
    for key in KEYS:
        f = schema.FIELDS[key]
        assert (f.kind, f.shape, f.frame, f.range.text) == ("vector6", (6,), "port axes", ">= 0")
        assert f.required and f.slot is None  # required inside the optional table
    assert schema.FIELDS[KEYS[0]].unit.split(", ") == ["N/m", "N m/rad"]
    assert schema.FIELDS[KEYS[1]].unit.split(", ") == ["N s/m", "N m s/rad"]
    assert schema.SECTIONS["maneuver.mechanism"][0] is False  # the prescribed model by default
    assert [f.key for f in schema.section("maneuver.mechanism")] == list(KEYS)
    assert schema.default("maneuver.mechanism.stiffness") is None
    assert ManeuverSpec(duration=1.0).mechanism is None


def test_the_keys_and_peaks_are_documented():
    text = (ROOT / "docs" / "scenario.md").read_text()
    assert text == schema.markdown()
    for key in KEYS:
        assert f"| `{key}` | vector6 | 6 | >= 0 | required |" in text
    assert "| `[maneuver.mechanism]` | no |" in text
    doc = (ROOT / "docs" / "json-output.md").read_text()
    section = doc.split("### maneuver (impedance)", 1)[1].split("\n### ", 1)[0]
    documented = re.findall(r"^\| `([a-z_]+)` \| (\S+) \|", section, re.M)
    assert documented == [("tracking_position", "m"), ("tracking_angle", "rad")] + [
        (k, unit) for k, (unit, _) in schema.PEAKS.items()
    ]


@pytest.mark.parametrize("key", KEYS)
@pytest.mark.parametrize(
    ("value", "pattern"),
    [
        ([1.0, 2.0, 3.0, 4.0, 5.0, -1e-12], r"entry 5 \(of 6\) must be >= 0"),
        ([-1.0, 2.0, 3.0, 4.0, 5.0, 6.0], r"entry 0 \(of 6\) must be >= 0, got -1"),
        ([1.0, 2.0, 3.0, 4.0, 5.0], "expected a list of 6 numbers"),
        ([1.0] * 7, "expected a list of 6 numbers"),
        ([1.0, 2.0, 3.0], "expected a list of 6 numbers"),
        (1.0, "expected a list of 6 numbers"),
        ([1.0, math.nan, 3.0, 4.0, 5.0, 6.0], "NaN or inf"),
        ([1.0, 2.0, math.inf, 4.0, 5.0, 6.0], "NaN or inf"),
        ([1.0, 2.0, 3.0, True, 5.0, 6.0], "boolean"),
        ("stiff", "string"),
    ],
)
def test_bad_values_name_the_key(key, value, pattern):
    with pytest.raises(InputError, match=pattern) as err:
        schema.FIELDS[key].check(value)
    assert err.value.field == key
    # the same error from a file and from Python
    d = soft()
    d["maneuver"]["mechanism"][key.rsplit(".", 1)[1]] = value
    assert key in fields(d)
    name = key.rsplit(".", 1)[1]
    kwargs = {"stiffness": GOOD, "damping": GOOD, name: value}
    with pytest.raises(InputError) as err:
        MechanismSpec(**kwargs)
    assert err.value.field == key


def test_zero_entries_are_allowed():
    """>= 0: a free axis (no stiffness, no damping) is a mechanism that lets it go."""
    spec = MechanismSpec([0.0] * 6, [0.0, 0.0, 0.0, 1.0, 1.0, 1.0])
    assert np.array_equal(spec.stiffness, np.zeros(6))


def test_the_table_is_checked_key_by_key():
    d = soft()
    d["maneuver"]["mechanism"]["mass"] = 1.0
    d["maneuver"]["mechanism"]["stiffness"] = [1.0] * 5
    del d["maneuver"]["mechanism"]["damping"]
    errors = {e.field: e.reason for e in Scenario.validate(d)}
    assert errors.keys() == {
        "maneuver.mechanism.mass",
        "maneuver.mechanism.stiffness",
        "maneuver.mechanism.damping",
    }
    assert errors["maneuver.mechanism.mass"] == "unknown key (allowed: stiffness, damping)"
    assert errors["maneuver.mechanism.damping"] == "missing (required)"
    d = soft()
    d["maneuver"]["mechanism"] = [1.0] * 6
    assert fields(d) == ["maneuver.mechanism"]


def test_python_tables_and_refusals():
    mv = ManeuverSpec(duration=10.0, mechanism={"stiffness": GOOD, "damping": GOOD})
    assert isinstance(mv.mechanism, MechanismSpec)
    with pytest.raises(InputError) as err:
        ManeuverSpec(duration=10.0, mechanism={"stiffness": GOOD, "damping": GOOD, "k": 1})
    assert err.value.field == "maneuver.mechanism.k"
    with pytest.raises(InputError) as err:
        ManeuverSpec(duration=10.0, mechanism="stiff")
    assert err.value.field == "maneuver.mechanism"
    mech = MechanismSpec(GOOD, GOOD)
    # a force law and the q(t), nu(t) form have no impedance counterpart
    with pytest.raises(InputError, match="force law") as err:
        ManeuverSpec(duration=10.0, mechanism=mech, forces=lambda t, state: [])
    assert err.value.field == "maneuver.mechanism"
    with pytest.raises(InputError, match="relative_position") as err:
        ManeuverSpec(
            duration=10.0,
            mechanism=mech,
            relative_position=lambda t: t,
            relative_angular_velocity=lambda t: t,
        )
    assert err.value.field == "maneuver.mechanism"


# ----------------------------------------------------- the bad-file corpus


def test_the_corpus_has_the_mechanism_cases():
    assert MECHANISM_CASES == [
        "mechanism-nan",
        "mechanism-negative-damping",
        "mechanism-negative-stiffness",
        "mechanism-unknown-key",
        "mechanism-wrong-length",
    ]
    for kind in MECHANISM_CASES:
        assert (BAD / CORPUS[kind]["file"]).is_file()


@pytest.mark.parametrize("kind", MECHANISM_CASES)
@pytest.mark.parametrize("command", ["check", "run"])
def test_bad_files_exit_2_naming_the_key(capsys, monkeypatch, kind, command):
    monkeypatch.chdir(BAD)
    code = main([command, CORPUS[kind]["file"]])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    assert re.search(r"maneuver\.mechanism\.(stiffness|damping|mass): ", err), err
    for pattern in CORPUS[kind]["expect"]:
        assert re.search(pattern, err), (pattern, err)
    # every file is soft-capture with one bad value: the rest of it is valid
    named = [ln for ln in err.splitlines() if not ln.endswith("problem(s)")]
    assert named and all("maneuver.mechanism." in ln for ln in named), err


# ---------------------------------------------------------- the TOML writer


def test_toml_round_trip_of_the_mechanism():
    sc = builtin("soft-capture")
    d = sc.to_dict()
    assert d["maneuver"]["mechanism"] == {
        "stiffness": [5.0e3, 5.0e3, 5.0e3, 2.0e4, 2.0e4, 2.0e4],
        "damping": [9.9e3, 9.9e3, 9.9e3, 2.7e4, 6.3e4, 6.3e4],
    }
    text = dumps_toml(d)
    assert "\n[maneuver.mechanism]\nstiffness = [5000.0, 5000.0, 5000.0, 20000.0," in text
    back = Scenario.from_dict(tomllib.loads(text))
    assert back.to_dict() == d
    assert np.array_equal(back.maneuver.mechanism.damping, sc.maneuver.mechanism.damping)
    # the prescribed model writes no table
    assert "mechanism" not in builtin("idss-3d").to_dict()["maneuver"]


def test_show_of_a_file_with_a_mechanism(capsys, tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text(builtin_path("soft-capture").read_text())
    assert main(["show", str(path)]) == 0
    out = capsys.readouterr().out
    assert Scenario.from_dict(tomllib.loads(out)).to_dict() == builtin("soft-capture").to_dict()


# ------------------------------------------------------------ the built-in


def test_soft_capture_is_idss_3d_with_an_impedance():
    d, ref = soft(), builtin_dict("idss-3d")
    mech = d["maneuver"].pop("mechanism")
    limits = d.pop("limits")
    assert d == ref  # the same vehicles, contact, profiles and latch
    assert set(limits) <= set(schema.LOADS)
    assert set(mech) == {"stiffness", "damping"}


def test_soft_capture_damping_ratio_is_the_stated_one():
    """The file's comments state zeta = 0.7 with c = 2 zeta sqrt(k m_eff): the
    reduced mass M m / (M + m) for translation, m's inertia about its port
    point (rendezvous axes turned into the port's, the main axes) for rotation."""
    text = builtin_path("soft-capture").read_text()
    assert "zeta = 0.7" in text
    sc = builtin("soft-capture")
    k, c = sc.maneuver.mechanism.stiffness, sc.maneuver.mechanism.damping
    M, m = float(sc.main.mass), float(sc.rendezvous.mass)
    rho = np.asarray(sc.contact.rendezvous_point)
    C = np.asarray(sc.rendezvous.attitude)
    J = C @ (sc.rendezvous.inertia + m * (rho @ rho * np.eye(3) - np.outer(rho, rho))) @ C.T
    masses = [M * m / (M + m)] * 3 + list(np.diag(J))
    zeta = c / (2.0 * np.sqrt(k * np.array(masses)))
    assert np.all(np.abs(zeta - 0.7) < 0.02), zeta


# ------------------------------------- the report, from a maneuver built here


def _impedance_result(samples: int = 21):
    """idss-3d's prescribed run with a made-up tracking error in its maneuver:
    the report reads the maneuver (duck-typed), so the numbers it prints are
    these.  |tracking_position| peaks at sample 7 (5 mm), |tracking_angle| at
    sample 12 (3 mrad); at T they are 0.6 mm and 0.8 mrad."""
    d = builtin_dict("soft-capture")
    d["maneuver"]["samples"] = samples
    mech = d["maneuver"].pop("mechanism")
    res = simulate(Scenario.from_dict(d, name="made-up"))
    d["maneuver"]["mechanism"] = mech
    sc = Scenario.from_dict(d, name="made-up")
    pos = np.zeros((samples, 3))
    ang = np.zeros((samples, 3))
    pos[7] = [3e-3, -4e-3, 0.0]
    pos[-1] = [0.0, 6e-4, 0.0]
    ang[12] = [0.0, 0.0, -3e-3]
    ang[-1] = [4.8e-4, 0.0, -6.4e-4]
    fields_ = {f.name: getattr(res.maneuver, f.name) for f in dataclasses.fields(res.maneuver)}
    fields_.update(mechanism="impedance", tracking_position=pos, tracking_angle=ang)
    m = SimpleNamespace(**fields_)
    return SimpleNamespace(scenario=sc, contact=res.contact, maneuver=m, latch=res.latch)


def test_tracking_peaks_and_latch_misalignment():
    r = _impedance_result()
    t = r.maneuver.t
    pk = report.peaks(r)
    assert list(pk)[-4:] == list(schema.PEAKS)
    assert pk["peak_tracking_position"] == {"value": pytest.approx(5e-3), "t": t[7]}
    assert pk["peak_tracking_angle"] == {"value": pytest.approx(3e-3), "t": t[12]}
    assert pk["latch_misalignment_position"] == {"value": pytest.approx(6e-4), "t": t[-1]}
    assert pk["latch_misalignment_angle"] == {"value": pytest.approx(8e-4), "t": t[-1]}
    # the loads and [limits] are those of any maneuver; no limit rates the tracking
    assert set(report.limits(r, pk)) == set(r.scenario.limits)
    # the prescribed model has no tracking error to report
    assert not set(schema.PEAKS) & set(report.peaks(simulate("idss-3d")))


def test_summary_shows_the_mechanism_and_its_tracking():
    from docking.io.summary import summary

    text = summary(_impedance_result())
    assert re.search(r"Continuous maneuver, T = 60 s \(21 samples\), mechanism impedance", text)
    assert re.search(r"stiffness K_t, port axes\s+N/m\s+\[ 5000,  5000,  5000\]", text)
    assert re.search(r"damping C_r, port axes\s+N m s/rad\s+\[ 27000,  63000,  63000\]", text)
    assert re.search(r"peak_tracking_position\s+m\s+0\.005\s", text)
    assert re.search(r"latch_misalignment_angle\s+rad\s+0\.0008\s+60$", text, re.M)
    plain = summary(simulate("idss-3d"))
    assert "impedance" not in plain and "tracking" not in plain


def test_csv_adds_the_tracking_columns(tmp_path):
    r = _impedance_result()
    path = report.write_csv(r, tmp_path)
    header = path.read_text().splitlines()[0].split(",")
    want = [f"tracking_position_{k} [m]" for k in (1, 2, 3)]
    want += [f"tracking_angle_{k} [rad]" for k in (1, 2, 3)]
    assert header[-6:] == want
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert np.array_equal(data[:, -6:-3], r.maneuver.tracking_position)
    assert np.array_equal(data[:, -3:], r.maneuver.tracking_angle)


# ------------------------------------------------------------- the figures


@pytest.fixture
def checked(monkeypatch):
    """Figure.savefig replaced by the layout check of tests/test_figures.py."""
    pytest.importorskip("matplotlib")
    from matplotlib.figure import Figure

    from tests.test_figures import layout_problems

    seen: dict[str, list[str]] = {}

    def check(fig, fname, *args, **kwargs):
        seen[Path(fname).name] = layout_problems(fig)

    monkeypatch.setattr(Figure, "savefig", check)
    return seen


def _runs(base):
    """Three made-up impedance runs around a prescribed one: M's rate and the
    torque off by 1e-5 rad/s, 1e-6 rad/s ... and 3, 1, 0.3 N m."""
    out = []
    for k, factor in enumerate((0.1, 1.0, 10.0)):
        m = base.maneuver
        scale = 10.0 ** (-k)
        mm = SimpleNamespace(
            t=m.t,
            Omega=np.asarray(m.Omega) + 1e-5 * scale * np.sin(np.asarray(m.t))[:, None],
            mechanism_torque=np.asarray(m.mechanism_torque) + 3.0 * scale,
        )
        mech = MechanismSpec(np.array(GOOD) * factor, np.array(GOOD) * math.sqrt(factor))
        sc = SimpleNamespace(maneuver=SimpleNamespace(mechanism=mech))
        out.append((factor, SimpleNamespace(maneuver=mm, scenario=sc)))
    return out


def test_comparison_figure_keeps_its_text_inside(checked, tmp_path):
    from docking.io import figstyle
    from docking.io.mechanism_plots import comparison_figure

    base = simulate("idss-3d")
    fig = comparison_figure(base, _runs(base), "soft-capture")
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels[0] == "prescribed" and len(labels) == 4
    assert "x0.1" in labels[1] and "500 N/m" in labels[1]
    figstyle.save(fig, tmp_path / "comparison.png")
    assert checked == {"comparison.png": []}


def test_tracking_figure_is_drawn_for_the_impedance_only(checked, tmp_path):
    from docking.io.plots import write_plots

    names = [p.name for p in write_plots(_impedance_result(), tmp_path)]
    assert "made-up-tracking-error.png" in names
    assert all(not problems for problems in checked.values()), checked
    assert not any("tracking" in p.name for p in write_plots(simulate("idss-3d"), tmp_path))


def test_compare_stiffness_is_checked_before_running(capsys, tmp_path):
    for args, pattern in (
        (["run", "soft-capture", "--compare-stiffness", "1"], "give --plot DIR too"),
        (
            ["run", "idss-3d", "--plot", str(tmp_path), "--compare-stiffness", "1"],
            r"needs an impedance mechanism \(\[maneuver\.mechanism\]\)",
        ),
        (
            ["run", "soft-capture", "--plot", str(tmp_path), "--compare-stiffness", "1,-2"],
            "positive finite numbers",
        ),
    ):
        assert main(args) == 2
        err = capsys.readouterr().err
        assert re.search(rf"--compare-stiffness: .*{pattern}", err), err
    assert not list(tmp_path.iterdir())


# ------------------------------------------------- with the physics (mech23)


def test_run_soft_capture_reports_the_tracking(capsys, tmp_path):
    assert main(["run", "soft-capture", "--json", "-"]) == 0
    d = json.loads(capsys.readouterr().out)
    keys = list(d["maneuver"])
    i = keys.index("VC_T")
    assert keys[i + 1 : i + 3] == ["tracking_position", "tracking_angle"]
    assert list(d["peaks"])[-4:] == list(schema.PEAKS)
    # the built-in's design: a millimetre-scale tracking error
    assert 1e-4 < d["peaks"]["peak_tracking_position"]["value"] < 1e-2
    # the loads are the wrench law's, with their peaks and [limits] as for any maneuver
    f = np.linalg.norm(d["maneuver"]["mechanism_force"], axis=1)
    assert d["peaks"]["mechanism_force"]["value"] == f.max()
    assert d["peaks"]["port_force"]["value"] == pytest.approx(f.max(), rel=1e-12)  # C_p = 1
    assert set(d["limits"]) == {"port_force", "port_moment", "latch_impulse"}
    assert d["limits"]["latch_impulse"]["peak"] == d["peaks"]["latch_impulse"]["value"] > 0
    pos = np.asarray(d["maneuver"]["tracking_position"])
    assert d["peaks"]["latch_misalignment_position"]["value"] == pytest.approx(
        float(np.linalg.norm(pos[-1])), rel=1e-12
    )


def test_soft_capture_figures_keep_their_text_inside(checked, tmp_path):
    from docking.io.mechanism_plots import write_comparison
    from docking.io.plots import write_plots

    write_plots(simulate("soft-capture"), tmp_path)
    write_comparison(builtin("soft-capture"), tmp_path)
    names = set(checked)
    assert {"soft-capture-tracking-error.png", "soft-capture-mechanism-comparison.png"} <= names
    assert all(not problems for problems in checked.values()), checked


def test_run_soft_capture_csv_and_comparison(capsys, tmp_path):
    argv = ["run", "soft-capture", "--plot", str(tmp_path), "--csv", str(tmp_path)]
    assert main([*argv, "--compare-stiffness", "1,100"]) == 0
    assert (tmp_path / "soft-capture-mechanism-comparison.png").is_file()
    header = (tmp_path / "soft-capture-maneuver.csv").read_text().splitlines()[0]
    assert header.endswith("tracking_angle_3 [rad]")
