"""Sensitivities and LinCov of the compliant contact's capture (issue 22, item 5):
central differences of the event-located run (docking.studies.compliant_sensitivity)
against the independent formulation (independent/compliant.py), against the
closed form of a head-on Kelvin-Voigt impact, and undefined where the sequence
of episodes changes."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest

import docking
from docking.io.scenario import Scenario, builtin, builtin_dict
from docking.studies import compliant_sensitivity as cs
from independent import compliant as ic

PEAK, TCAP = "capture.peak_contact_force", "capture.t_capture"


@pytest.fixture(scope="module")
def drogue() -> Scenario:
    return builtin("probe-drogue")


@pytest.fixture(scope="module")
def drogue_sens(drogue):
    return docking.sensitivity(
        drogue, wrt=["contact.stiffness", "rendezvous.velocity", "rendezvous.mass", "main.velocity"]
    )


def independent_run(sc: Scenario, key: str, index: int | None, d: float) -> dict:
    """The independent formulation's capture of ``sc`` with ``key`` (component
    ``index``) moved by ``d``: its own integration and events, no product code
    beyond reading the scenario's numbers."""
    kw = copy.deepcopy(sc.capture_arguments())
    M, m = sc.main, sc.rendezvous
    vals = {
        "main.mass": float(M.mass),
        "rendezvous.mass": float(m.mass),
        "rendezvous.velocity": np.array(m.velocity, dtype=float),
        "contact.stiffness": float(kw["stiffness"]),
    }
    if index is None:
        vals[key] += d
    else:
        vals[key][index] += d
    return ic.capture(
        vals["main.mass"], M.inertia, M.velocity, M.angular_velocity,
        vals["rendezvous.mass"], m.inertia, m.attitude, vals["rendezvous.velocity"],
        m.angular_velocity, kw["position"], kw["probes"], kw["guides"], kw["capture"],
        stiffness=vals["contact.stiffness"], damping=kw["damping"],
        restitution=kw["restitution"], friction=kw["friction"],
        friction_velocity=kw["friction_velocity"], duration=kw["duration"], samples=2,
    )  # fmt: skip


# Steps of the reference differences.  (The reference decides a capture by
# re-evaluating s^2 <= max_speed^2 at the located root of the speed event, which
# can fall on the wrong side: at k - 200 N/m or m + 7 kg it misses the capture
# the product finds at the same instant and escapes; these steps avoid that.)
@pytest.fixture(scope="module")
def independent_nominal(drogue) -> dict:
    return independent_run(drogue, "contact.stiffness", None, 0.0)


@pytest.mark.parametrize(
    ("key", "index", "h"),
    [
        ("contact.stiffness", None, 50.0),  # 2.5e-4 k
        ("rendezvous.velocity", 0, 1e-4),  # the closing component
        ("rendezvous.velocity", 1, 1e-4),  # the lateral drift
        ("rendezvous.mass", None, 3.5),  # 5e-4 m
    ],
)
def test_the_derivatives_agree_with_central_differences_of_the_independent_formulation(
    drogue, drogue_sens, independent_nominal, key, index, h
):
    """Item 5: on the built-in probe-drogue (three bumps, friction, e = 0.5,
    captured), ∂(peak force, t_capture)/∂input against a central difference of
    the independent scipy formulation, to 1e-4 relative."""
    plus, minus = independent_run(drogue, key, index, h), independent_run(drogue, key, index, -h)
    nominal = independent_nominal
    for run in (plus, minus):  # the same episode sequence: the difference is a derivative
        assert run["captured"] and run["bumps"] == nominal["bumps"] == 3
    for out, field in ((PEAK, "peak_contact_force"), (TCAP, "t_capture")):
        ref = (plus[field] - minus[field]) / (2 * h)
        got = drogue_sens[out][key] if index is None else drogue_sens[out][key][index]
        assert np.isfinite(got)
        assert abs(float(got) - ref) <= 1e-4 * abs(ref), (out, key, index, float(got), ref)
        assert float(drogue_sens.nominal[out]) == pytest.approx(nominal[field], rel=1e-8)


def test_a_faster_approach_is_captured_sooner_and_only_relative_velocity_counts(drogue_sens):
    """The momentum-like check: the probe closes along -X1 (m's velocity x < 0),
    so a larger closing speed -(u - U).X1 brings the capture earlier and the
    peak force higher; and the run depends on the two velocities only through
    their difference (Galilean invariance: ∂/∂U = -∂/∂u)."""
    dt_du = drogue_sens[TCAP]["rendezvous.velocity"]
    dF_du = drogue_sens[PEAK]["rendezvous.velocity"]
    assert -dt_du[0] < 0  # d t_capture / d (closing speed)
    assert -dF_du[0] > 0  # d peak force / d (closing speed)
    # t_capture ~ distance / speed: 0.8 m to the apex at 0.1 m/s, so of order 0.8/0.1^2
    assert 10.0 < dt_du[0] < 500.0
    for out in (PEAK, TCAP):
        du, dU = drogue_sens[out]["rendezvous.velocity"], drogue_sens[out]["main.velocity"]
        np.testing.assert_allclose(dU, -du, rtol=1e-5, atol=1e-7 * np.abs(du).max())


def head_on(duration: float = 10.0) -> dict:
    """A frictionless head-on impact of the probe on a plane, along the line
    through both mass centres (no lever arm: a two-mass Kelvin-Voigt impact),
    never captured (the capture sphere is off the path)."""
    d = builtin_dict("probe-drogue")
    for k in ("maneuver", "latch", "port", "limits"):
        d.pop(k, None)
    d["rendezvous"].update(position=[12.7, 0.0, 0.0], velocity=[-0.1, 0.0, 0.0])
    d["rendezvous"]["angular_velocity"] = [0.0, 0.0, 0.0]
    d["contact"].update(friction=0.0, duration=duration)
    d["contact"]["guide"] = [{"shape": "plane", "point": [9.3, 0.0, 0.0], "axis": [1, 0, 0]}]
    d["contact"]["capture"] = {"point": [9.0, 5.0, 0.0], "radius": 0.01, "max_speed": 0.01}
    return d


def test_a_head_on_impact_has_the_closed_form_elasticities():
    """Two masses on a line, e fixed (zeta fixed): F_peak = v sqrt(k m_eff) phi(zeta),
    m_eff = M m / (M + m).  So the elasticities of the peak force are exactly
    1/2 for k, 1 for the closing speed and M / (2 (M + m)) for m.  The run
    escapes: t_capture has no derivative, and the note says so."""
    sc = Scenario.from_dict(head_on())
    wrt = ["contact.stiffness", "rendezvous.velocity", "rendezvous.mass", "contact.friction"]
    s = docking.sensitivity(sc, wrt=wrt)
    M, m = float(sc.main.mass), float(sc.rendezvous.mass)
    assert s.elasticity(PEAK, "contact.stiffness") == pytest.approx(0.5, abs=1e-6)
    assert s.elasticity(PEAK, "rendezvous.velocity")[0] == pytest.approx(1.0, abs=1e-6)
    assert s.elasticity(PEAK, "rendezvous.mass") == pytest.approx(M / (2 * (M + m)), abs=1e-6)
    # the sideways components of the velocity act at second order only
    assert np.all(np.abs(s[PEAK]["rendezvous.velocity"][1:]) < 1e-6 * float(s.nominal[PEAK]) / 0.1)
    assert math.isnan(float(s.nominal[TCAP]))
    assert np.all(np.isnan(s[TCAP]["rendezvous.velocity"]))
    assert any("escapes" in n for n in s.notes)
    # mu = 0 is the end of its range: no central difference, undefined with its note
    assert math.isnan(float(s[PEAK]["contact.friction"]))
    assert any(n.startswith("contact.friction [-]: its scale is 0") for n in s.notes), s.notes


def test_an_entry_near_an_episode_sequence_change_is_undefined_with_its_note():
    """The probe touches the plane 1e-4 s before the horizon: moving m back by
    the step h (5e-5 m, 5e-4 s of flight) removes the episode, so the
    derivatives along X1 are undefined (NaN, and a note naming the input),
    never a number; the sideways components keep the sequence and theirs."""
    touch = (12.7 - 2.6 - 0.05 - 9.3) / 0.1  # s: the gap closes at 0.1 m/s
    sc = Scenario.from_dict(head_on(duration=touch + 1e-4))
    s = docking.sensitivity(sc, outputs=[PEAK], wrt=["rendezvous.position"])
    J = s[PEAK]["rendezvous.position"]
    assert math.isnan(J[0]) and np.all(np.isfinite(J[1:]))
    note = [n for n in s.notes if n.startswith("rendezvous.position.x")]
    assert len(note) == 1, s.notes
    assert "the sequence of episodes changes within ±5e-05 m (1 episodes -> 0)" in note[0]
    sideways = ("rendezvous.position.y", "rendezvous.position.z")
    assert not any(n.startswith(sideways) for n in s.notes)


def test_keys_without_a_derivative_are_refused_by_name(drogue):
    from docking.model.validate import InputError

    for out in ("capture.bumps", "latch.impulse"):
        with pytest.raises(InputError) as e:
            docking.sensitivity(drogue, outputs=[out], wrt=["contact.stiffness"])
        assert e.value.field == out
    for key in ("contact.damping", "contact.model", "contact.probe"):  # e is given, not c
        with pytest.raises(InputError) as e:
            docking.sensitivity(drogue, wrt=[key])
        assert e.value.field == key
    with pytest.raises(InputError) as e:
        docking.sensitivity(drogue, wrt=["contact.stiffness"], rtol=1e-8)
    assert e.value.field == "rtol"
    # the maneuver and the latch act after the capture: exactly zero, no runs
    s = docking.sensitivity(drogue, wrt=["maneuver.duration", "latch.port_position"])
    assert float(s[PEAK]["maneuver.duration"]) == 0.0
    assert not np.any(s[TCAP]["latch.port_position"])


def test_lincov_propagates_the_dispersions_through_the_jacobian(drogue, drogue_sens):
    sigma = np.array([0.004, 0.002, 0.0])
    lc = docking.lincov(
        drogue, [PEAK, TCAP],
        dispersions={"rendezvous.velocity": {"distribution": "normal", "sigma": sigma.tolist()}},
    )  # fmt: skip
    for out in (PEAK, TCAP):
        J = drogue_sens[out]["rendezvous.velocity"]
        assert float(lc.sigma[out]) == pytest.approx(math.sqrt(J**2 @ sigma**2), rel=1e-9)
        assert float(lc.mean[out]) == pytest.approx(float(drogue_sens.nominal[out]), rel=1e-12)
    assert cs.VALIDITY in lc.notes


def test_cli_sensitivity_of_probe_drogue_prints_the_peak_force_rows(capsys, tmp_path):
    from docking.io.cli import main

    assert main(["sensitivity", "probe-drogue"]) == 0
    out = capsys.readouterr().out
    assert "capture.peak_contact_force [N]" in out and "capture.t_capture [s]" in out
    rows = [ln for ln in out.splitlines() if ln.startswith("  contact.stiffness ")]
    assert len(rows) == 2 and "N per N/m" in rows[0] and "s per N/m" in rows[1]
    assert "note: compliant contact" in out and "sequence of episodes" in out
    # the JSON form, and LinCov from a [dispersions] table (docking sweep --method lincov)
    assert main(["sensitivity", "probe-drogue", "--wrt", "contact.stiffness", "--json", "-"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["sensitivity"][PEAK]["contact.stiffness"]["unit"] == "N per N/m"
    assert any("sequence of episodes" in n for n in d["notes"])
    import tomli_w

    src = builtin_dict("probe-drogue")
    src["dispersions"] = {"contact.stiffness": {"distribution": "normal", "sigma": 1e4}}
    path = tmp_path / "drogue-sweep.toml"
    path.write_bytes(tomli_w.dumps(src).encode())
    assert main(["sweep", str(path), "--method", "lincov"]) == 0
    out = capsys.readouterr().out
    assert any(ln.startswith("peak_contact_force") for ln in out.splitlines())
    assert any(ln.startswith("t_capture") for ln in out.splitlines())
