"""The compliant model's scenario side (issue 22): its keys parsed into the
ContactSpec, every bad value refused naming its key, the round trip through
``to_dict``, and the arguments handed to ``docking.capture``."""

from __future__ import annotations

import copy
import json
import math
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from docking import InputError
from docking.io import capture_plots, report, schema, sweep_plots, toml_writer
from docking.io.scenario import (
    CaptureSpec,
    ContactSpec,
    GuideSpec,
    ProbeSpec,
    Scenario,
    builtin,
    builtin_dict,
)
from docking.io.summary import summary
from docking.studies import sweep as sw


@pytest.fixture
def pd() -> dict:
    return builtin_dict("probe-drogue")


def fields(d: dict) -> list[str]:
    return [e.field for e in Scenario.validate(d)]


def test_probe_drogue_parses_into_the_contact_spec():
    sc = builtin("probe-drogue")
    ct = sc.contact
    assert ct.model == "compliant" and ct.stiffness == 2.0e5 and ct.restitution == 0.5
    assert ct.damping is None and ct.friction == 0.1 and ct.duration > 0
    assert ct.friction_velocity is None  # the default, given where it acts
    (probe,) = ct.probes
    (guide,) = ct.guides
    assert isinstance(probe, ProbeSpec) and probe.radius == 0.05
    assert isinstance(guide, GuideSpec) and guide.shape == "cone"
    assert guide.half_angle_deg == 30.0
    assert isinstance(ct.capture, CaptureSpec)
    # the socket is the capture: the chain after it reads these two
    assert ct.socket_implied
    assert np.array_equal(ct.main_point, ct.capture.point)
    assert np.array_equal(ct.rendezvous_point, probe.center)
    assert np.array_equal(sc.rendezvous_position, [12.7, 0.12, 0.05])


def test_capture_arguments_are_the_contracts_keywords():
    sc = builtin("probe-drogue")
    kw = sc.capture_arguments()
    assert set(kw) == {
        "position",
        "probes",
        "guides",
        "capture",
        "stiffness",
        "damping",
        "restitution",
        "friction",
        "friction_velocity",
        "duration",
    }
    assert kw["friction_velocity"] == schema.FRICTION_VELOCITY == 1e-3
    assert kw["probes"] == [{"center": [2.6, 0.0, 0.0], "radius": 0.05}]
    assert kw["guides"][0] == {
        "shape": "cone",
        "point": [9.3, 0.0, 0.0],
        "axis": [1.0, 0.0, 0.0],
        "half_angle_deg": 30.0,
        "length": 0.6,
    }
    assert kw["damping"] is None and kw["restitution"] == 0.5
    with pytest.raises(InputError, match="compliant"):
        builtin("idss-3d").capture_arguments()
    with pytest.raises(InputError, match="contact.model"):
        sc.solve_contact()


def test_round_trip_through_to_dict(pd):
    sc = Scenario.from_dict(pd)
    d = sc.to_dict()
    assert "main_point" not in d["contact"] and d["rendezvous"]["position"] == [12.7, 0.12, 0.05]
    again = Scenario.from_dict(copy.deepcopy(d))
    assert again.to_dict() == d
    assert again.capture_arguments().keys() == sc.capture_arguments().keys()


def test_a_plane_guide_takes_no_cone_keys(pd):
    pd["contact"]["guide"].append(
        {"shape": "plane", "point": [9.0, 0.0, 0.0], "axis": [1.0, 0.0, 0.0], "length": 1.0}
    )
    assert fields(pd) == ["contact.guide[1].length"]
    pd["contact"]["guide"][1] = {"shape": "cone", "point": [9.0, 0, 0], "axis": [1.0, 0, 0]}
    assert fields(pd) == ["contact.guide[1].half_angle_deg", "contact.guide[1].length"]


def test_the_gap_of_a_cone_and_a_plane_in_closed_form():
    """Written out: a sphere on a cone's axis at axial distance x has gap
    x sin(alpha) - r; at a point of the wall it is -r; past the extent
    L cos(alpha) it has none.  A plane's is the height above it minus r."""
    alpha = 25.0
    cone = GuideSpec("cone", [1.0, 2.0, 3.0], [0.0, 0.0, 2.0], alpha, 0.8)
    a = math.radians(alpha)
    for x in (0.1, 0.4, 0.7):
        assert cone.gap([1.0, 2.0, 3.0 + x], 0.05) == pytest.approx(x * math.sin(a) - 0.05)
    s = 0.5  # slant distance along the wall, in the x-z plane of the guide
    wall = [1.0 + s * math.sin(a), 2.0, 3.0 + s * math.cos(a)]
    assert cone.gap(wall, 0.05) == pytest.approx(-0.05, abs=1e-12)
    assert cone.gap([1.0, 2.0, 3.0 + 0.8 * math.cos(a) + 1e-6], 0.05) is None
    assert cone.gap([1.0, 2.0, 2.99], 0.05) is None
    plane = GuideSpec("plane", [0.0, 0.0, 1.0], [0.0, 3.0, 4.0])
    assert plane.gap([0.0, 3.0, 5.0], 0.5) == pytest.approx(5.0 - 0.5)


def test_a_probe_inside_a_guide_at_the_start_is_refused(pd):
    pd["rendezvous"]["position"] = [12.2, 0.35, 0.0]  # probe 0.3 m in, outside the wall
    errors = Scenario.validate(pd)
    assert [e.field for e in errors] == ["contact.probe[0].center"]
    assert "inside contact.guide[0]" in errors[0].reason
    pd["rendezvous"]["position"] = [12.2, 0.0, 0.0]  # on the axis: clear of the wall
    assert fields(pd) == []


def test_a_probe_that_starts_captured_is_refused(pd):
    pd["rendezvous"]["position"] = [9.43 + 2.6, 0.0, 0.0]
    errors = Scenario.validate(pd)
    assert "contact.probe[0].center" in [e.field for e in errors]
    assert any("starts captured" in e.reason for e in errors)


@pytest.mark.parametrize(
    "key, value, field",
    [
        ("restitution", 0.0, "contact.restitution"),
        ("friction", math.inf, "contact.friction"),
        ("normal", [1.0, 0.0, 0.0], "contact.normal"),
        ("relative_velocity", [0.0, 0.0, 0.0], "contact.relative_velocity"),
    ],
)
def test_keys_the_compliant_model_refuses(pd, key, value, field):
    pd["contact"][key] = value
    assert field in fields(pd)


def test_compliant_keys_belong_to_the_compliant_model(pd):
    d = builtin_dict("impact-bounce")
    d["contact"]["stiffness"] = 1e5
    d["rendezvous"]["position"] = [1.0, 0.0, 0.0]
    d["limits"] = {"contact_force": 1e4}
    got = fields(d)
    assert {"contact.stiffness", "rendezvous.position", "limits.contact_force"} <= set(got)
    del pd["contact"]["probe"], pd["contact"]["capture"]
    assert {"contact.probe", "contact.capture"} <= set(fields(pd))


def test_a_maneuver_after_a_capture_starts_from_it(pd):
    pd["maneuver"]["translation"] = "minimum-jerk"
    assert fields(pd) == ["maneuver.translation"]


def test_the_specs_check_from_python():
    with pytest.raises(InputError) as err:
        ContactSpec(
            model="compliant",
            stiffness=-1.0,
            probes=[{"center": [1.0, 0.0], "radius": 0.1}],
            guides=[{"shape": "cone", "point": [0, 0, 0], "axis": [1, 0, 0], "half_angle_deg": 0}],
            capture={"point": [0, 0, 0], "radius": 0.1, "max_speed": -1},
        )
    got = [e.field for e in getattr(err.value, "errors", [err.value])]
    assert got == [
        "contact.stiffness",
        "contact.probe[0].center",
        "contact.guide[0].half_angle_deg",
        "contact.capture.max_speed",
    ]
    with pytest.raises(InputError, match=r"contact\.main_point: missing"):
        ContactSpec(model="prescribed")


# ---------------------------------------------------------------- outputs


def _episode(probe, guide, start, end, peak, impulse):
    return SimpleNamespace(
        probe=probe,
        guide=guide,
        start=start,
        end=end,
        peak_normal_force=peak,
        impulse_on_main=np.asarray(impulse, dtype=float),
    )


class _Capture(SimpleNamespace):
    """A CaptureResult's fields (CONTRACT: docking.capture), for the rendering alone."""

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in ("captured", "t_capture", "t_end", "bumps")}
        d["peak_contact_force"] = self.peak_contact_force
        d["episodes"] = [
            {
                "probe": e.probe,
                "guide": e.guide,
                "start": e.start,
                "end": e.end,
                "peak_normal_force": e.peak_normal_force,
                "impulse_on_main": e.impulse_on_main.tolist(),
            }
            for e in self.episodes
        ]
        for k in ("time", "probe_centers", "contact_force", "contact_moment"):
            d[k] = np.asarray(getattr(self, k)).tolist()
        d["main_angular_velocity"] = np.asarray(self.main_angular_velocity).tolist()
        d["final"] = {}
        return d


def _fake_capture(captured: bool, n: int = 50) -> _Capture:
    t = np.linspace(0.0, 8.0, n)
    f = np.zeros((n, 3))
    f[20:25, 0] = -np.array([100.0, 400.0, 900.0, 400.0, 100.0])
    f[40:, 1] = 250.0
    eps = (
        _episode(0, 0, t[20], t[24], 900.0, [-1.0, 0, 0]),
        _episode(0, 0, t[40], math.nan, 250.0, [0, 2.0, 0]),
    )
    pc = np.zeros((n, 1, 3))
    pc[:, 0, 0] = np.linspace(10.1, 9.45, n)
    return _Capture(
        captured=captured,
        t_capture=8.0 if captured else math.nan,
        t_end=8.0,
        episodes=eps,
        bumps=2,
        peak_contact_force=900.0,
        time=t,
        probe_centers=pc,
        contact_force=f,
        contact_moment=np.zeros((n, 3)),
        main_angular_velocity=np.zeros((n, 3)),
    )


def _escape_result(captured=False):
    return SimpleNamespace(
        scenario=builtin("probe-drogue"),
        capture=_fake_capture(captured),
        contact=None,
        maneuver=None,
        latch=None,
    )


def test_the_json_capture_section_writes_nan_as_null():
    res = _escape_result()
    out = report.extend({}, res)
    cap = out["capture"]
    assert cap["t_capture"] is None and cap["episodes"][1]["end"] is None
    assert cap["episodes"][0]["end"] == pytest.approx(8.0 * 24 / 49)
    json.dumps(out, allow_nan=False)  # JSON-ready: no NaN anywhere
    # the contact_force peak: its value and the time of the largest sample
    assert out["peaks"]["contact_force"] == {"value": 900.0, "t": pytest.approx(8.0 * 22 / 49)}
    assert "contact_impulse" not in out["peaks"]  # an escape has no socket contact
    lim = out["limits"]["contact_force"]
    assert lim["limit"] == 2.0e4 and lim["margin"] == pytest.approx(2.0e4 / 900.0 - 1)


def test_the_contact_force_limit_is_checked():
    res = _escape_result()
    sc = Scenario.from_dict({**builtin_dict("probe-drogue"), "limits": {"contact_force": 800.0}})
    res.scenario = sc
    with pytest.raises(report.LimitExceeded, match="contact_force peak 900 N > limit 800 N"):
        report.check_limits(res)


def test_the_summary_has_a_capture_section():
    text = summary(_escape_result())
    assert "Compliant contact until capture (k = 200000 N/m, e = 0.5, mu = 0.1)" in text
    assert "no: escaped (not captured by t = 8 s)" in text
    assert re.search(r"bumps \(contact episodes\)\s+-\s+2", text)
    assert re.search(r"contact_force\s+N\s+900\s", text)  # the peaks table
    assert "(in contact)" in text  # the last episode has not ended
    assert "Initial contact" not in text  # no impulsive contact after an escape
    assert "yes, at t = 8 s" in summary(_escape_result(captured=True))


def test_the_capture_figures_are_written(tmp_path):
    paths = capture_plots.write_capture_plots(_escape_result(), tmp_path)
    assert [p.name for p in paths] == [
        "probe-drogue-capture-path.png",
        "probe-drogue-contact-force.png",
        "probe-drogue-capture-rate.png",
    ]
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_the_guide_frame_is_orthonormal_with_the_axis_first():
    g = GuideSpec("cone", [9.3, 0, 0], [0.0, 0.0, 2.0], 30.0, 0.6)
    pts = np.array([[9.3, 0.1, 0.0], [9.3, -0.2, 0.01], [9.3, 0.3, 0.0]])
    F = capture_plots.guide_frame(g, pts)
    assert np.allclose(F @ F.T, np.eye(3), atol=1e-12)
    assert np.allclose(F[0], [0, 0, 1]) and abs(F[1] @ [0, 1, 0]) > 0.99


# ---------------------------------------------------------------- sweeps


def _wilson(k: int, n: int) -> tuple[float, float]:
    """Written out (Wilson 1927): (p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)."""
    z = 1.959963984540054
    p = k / n
    mid, half = p + z * z / (2 * n), z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (mid - half) / (1 + z * z / n), (mid + half) / (1 + z * z / n)


SWEEP = {
    "rendezvous.position": {
        "distribution": "uniform",
        "low": [12.7, -0.3, -0.3],
        "high": [12.7, 0.3, 0.3],
    },
    "rendezvous.velocity": {"distribution": "normal", "sigma": [0.02, 0.01, 0.01]},
    "contact.friction": {"distribution": "uniform", "low": 0.05, "high": 0.2},
}


def test_a_compliant_sweep_records_the_capture(monkeypatch, tmp_path):
    """The sweep's plumbing, each case's outcome a known function of its inputs
    (captured iff the lateral start offset |y| < 0.15 m): the records, the
    capture probability with Wilson's interval, and the capture map's inputs."""
    import docking.phases.simulate as simulate_module

    def fake(sc):
        y = float(sc.rendezvous_position[1])
        cap = _fake_capture(abs(y) < 0.15)
        cap.bumps = 1 + int(10 * abs(y))
        cap.peak_contact_force = 1000.0 * (1 + abs(y))
        if cap.captured:
            cap.t_capture = 5.0 + abs(y)
        return SimpleNamespace(scenario=sc, capture=cap, contact=None, maneuver=None, latch=None)

    monkeypatch.setattr(simulate_module, "simulate", fake)
    d = {**builtin_dict("probe-drogue"), "dispersions": copy.deepcopy(SWEEP)}
    res = sw.sweep(d, 120, workers=1, seed=3)
    cols = res.columns
    y = cols["rendezvous.position.y"]
    assert np.array_equal(cols["captured"], (np.abs(y) < 0.15).astype(float))
    assert np.array_equal(np.isnan(cols["t_capture"]), np.abs(y) >= 0.15)
    assert np.allclose(cols["bumps"], 1 + np.floor(10 * np.abs(y)))
    assert np.allclose(cols["peak_contact_force"], 1000.0 * (1 + np.abs(y)))
    assert np.all(np.isnan(cols["latch_impulse"]))  # the fake has no latch
    k = int(np.count_nonzero(np.abs(y) < 0.15))
    lo, hi = _wilson(k, 120)
    text = sw.summary_table(cols, res.outputs)
    assert (
        f"capture probability: {k}/120 = {100 * k / 120:.4g} % (Wilson 95 %: "
        f"{100 * lo:.4g}-{100 * hi:.4g} %)" in text
    )
    # t_capture's percentiles are those of the captured cases
    assert sw.percentiles(cols, ["t_capture"])["t_capture"]["max"] == pytest.approx(
        5.0 + np.max(np.abs(y[np.abs(y) < 0.15]))
    )
    a, b = sweep_plots.map_inputs(cols, res.inputs)
    assert a == "rendezvous.position.y"
    paths = sw.write_plots(res, tmp_path, map_keys=("rendezvous.position.y", "contact.friction"))
    assert tmp_path / "capture_map.png" in paths
    with pytest.raises(InputError, match=r"--map.*not a dispersed input"):
        sweep_plots.check_map("rendezvous.position.y,main.mass", res.inputs)
    with pytest.raises(InputError, match=r"--map: expected two"):
        sweep_plots.check_map("rendezvous.position.y")


def test_compliant_dispersions_name_their_key():
    d = {
        **builtin_dict("probe-drogue"),
        "dispersions": {
            "contact.damping": {"distribution": "uniform", "low": 1.0, "high": 2.0},
            "contact.main_point": {"distribution": "normal", "sigma": 0.01},
        },
    }
    with pytest.raises(InputError) as err:
        sw.sweep(d, 4, workers=1)
    got = [e.field for e in getattr(err.value, "errors", [err.value])]
    assert got == ["dispersions.contact.damping", "dispersions.contact.main_point"]
    d = {
        **builtin_dict("idss-3d"),
        "dispersions": {"rendezvous.position": {"distribution": "normal", "sigma": 0.01}},
    }
    with pytest.raises(InputError, match="dispersions.rendezvous.position: only with"):
        sw.sweep(d, 4, workers=1)


# ---------------------------------------------------------------- end to end


@pytest.fixture(scope="module")
def probe_drogue():
    from docking import simulate

    return simulate("probe-drogue")


def test_probe_drogue_is_captured_after_two_bumps_then_latches(probe_drogue):
    res = probe_drogue
    cap, ct = res.capture, res.scenario.contact
    assert cap.captured and res.maneuver is not None and res.latch is not None
    ended = [e for e in cap.episodes if np.isfinite(e.end)]
    assert len(ended) >= 2 and cap.bumps == len(cap.episodes)
    # the capture condition, checked on the last sample: within the sphere of the socket
    centre = np.asarray(cap.probe_centers)[-1, cap.capture_probe]
    assert np.linalg.norm(centre - ct.capture.point) <= ct.capture.radius + 1e-9
    # the peak is at least every sampled force, and the JSON's peak is it
    f = np.linalg.norm(np.asarray(cap.contact_force), axis=1)
    assert f.max() <= cap.peak_contact_force * (1 + 1e-12)
    d = res.to_dict()
    assert d["peaks"]["contact_force"]["value"] == cap.peak_contact_force
    assert (
        d["capture"]["t_capture"] == cap.t_capture
        and d["meta"]["scenario"]["contact"]["model"] == "compliant"
    )
    json.dumps(d, allow_nan=False)


def test_the_documented_capture_keys_are_the_output(probe_drogue):
    text = (Path(__file__).parent.parent / "docs" / "json-output.md").read_text()
    section = text.split("### capture (compliant)")[1].split("###")[0]
    keys = re.findall(r"^\| `([a-z_]+)` \|", section, re.M)
    assert keys == list(probe_drogue.to_dict()["capture"])


def test_run_probe_drogue_writes_the_figures_and_checks_the_force_limit(tmp_path, capsys):
    from docking.io.cli import main

    out = tmp_path / "pd.json"
    assert main(["run", "probe-drogue", "--json", str(out), "--plot", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "Compliant contact until capture" in text and "Capture at the socket" in text
    names = {p.name for p in tmp_path.glob("*.png")}
    assert {"probe-drogue-capture-path.png", "probe-drogue-contact-force.png"} <= names
    assert "probe-drogue-port-loads.png" in names  # the maneuver after the capture
    d = builtin_dict("probe-drogue")
    d["limits"]["contact_force"] = 1000.0
    path = tmp_path / "tight.toml"
    path.write_text(toml_writer.dumps_toml(d))
    assert main(["run", str(path)]) == 3
    assert "contact_force peak" in capsys.readouterr().err


def test_an_escape_reports_no_capture(tmp_path, capsys):
    from docking.io.cli import main

    d = builtin_dict("probe-drogue")
    d["contact"]["duration"] = 2.0  # over before the first touch (at about 3.4 s)
    path = tmp_path / "short.toml"
    path.write_text(toml_writer.dumps_toml(d))
    assert main(["run", str(path), "--json", "-"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["capture"]["captured"] is False and out["capture"]["t_capture"] is None
    assert out["capture"]["bumps"] == 0 and "maneuver" not in out and "contact" not in out
    assert main(["run", str(path), "--plot", str(tmp_path), "--csv", str(tmp_path)]) == 0
    std = capsys.readouterr()
    assert "no: escaped (not captured by t = 2 s)" in std.out
    assert "no time series written" in std.err
    names = {p.name for p in tmp_path.glob("*.png")}
    assert names == {"short-capture-path.png", "short-contact-force.png", "short-capture-rate.png"}


@pytest.mark.parametrize(
    "argv",
    [
        # sensitivity and lincov take central differences of the capture
        # (tests/test_compliant_sensitivity.py); the optimiser needs the engine
        ["optimize", "probe-drogue", "--objective", "peak-force"],
    ],
)
def test_the_optimiser_refuses_a_compliant_contact(argv, capsys):
    from docking.io.cli import main

    assert main(argv) == 2
    assert "contact.model: " in capsys.readouterr().err


def test_the_start_check_gap_agrees_with_the_derived_geometry():
    """The io layer's closed-form gap (the start check) against the derived
    one the integration uses (generated compliant_gap_cone / _plane), seeded
    random 3-D cases."""
    from docking.engine.loader import load

    cone_fn = load("compliant_gap_cone").function
    plane_fn = load("compliant_gap_plane").function
    rng = np.random.default_rng(22)
    checked = 0
    for _ in range(200):
        apex, axis = rng.normal(size=3), rng.normal(size=3)
        alpha, length, r = rng.uniform(5.0, 80.0), rng.uniform(0.2, 2.0), rng.uniform(0.01, 0.2)
        centre = apex + rng.normal(size=3) * 0.7
        g = GuideSpec("cone", apex, axis, alpha, length).gap(centre, r)
        if g is None:
            continue
        out = cone_fn(centre, np.zeros(3), r, apex, axis, math.radians(alpha), length, 1e-12)
        assert g == pytest.approx(float(out[0]), abs=1e-12)
        checked += 1
        p = GuideSpec("plane", apex, axis).gap(centre, r)
        out = plane_fn(centre, np.zeros(3), r, apex, axis)
        assert p == pytest.approx(float(out[0]), abs=1e-12)
    assert checked > 20


def test_the_python_optimiser_names_the_compliant_contact_model():
    """From Python, too, the refusal names contact.model (it used to blame a
    missing contact.relative_velocity)."""
    import docking

    with pytest.raises(docking.InputError, match=r"contact\.model"):
        docking.optimize("probe-drogue", "peak-force")
