"""The docking engine: one CasADi function p -> every output of the docking.

- the layout of p comes from the generated ports and the parameter tables;
- the engine agrees with the independent formulation (two free bodies and a
  constraint wrench, scipy) on random 3-D scenarios with forces and gravity;
- it is differentiable end to end (integrator included);
- simulate() and the sweep give bit-identical records for the same samples;
- docs/engine.md shows the layout and outputs of the code;
- contact(), latch() and simulate() name the inputs that drive a result out
  of floating-point range.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import independent as ind
from docking import Vehicle, contact, latch
from docking.engine import api as engine
from docking.engine import loader as _loader
from docking.io import schema
from docking.io.scenario import Scenario, builtin, builtin_dict
from docking.model.validate import InputError
from docking.phases.simulate import simulate
from docking.studies import sweep as sw
from tests.conftest import loaded_idss_text

TOL = 1e-8
SAMPLES = 41
DOC = Path(__file__).resolve().parents[1] / "docs" / "engine.md"


def _rel(got, want, floor=1e-300) -> float:
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    return float(np.max(np.abs(got - want)) / max(float(np.max(np.abs(want))), floor))


# --------------------------------------------------------------------------
# layout


def test_layout_comes_from_the_generated_ports_and_parameter_tables():
    st = engine.REFERENCE
    slots = engine.layout(st)
    # contiguous, and what the function takes
    assert slots[0].start == 0
    assert all(a.stop == b.start for a, b in zip(slots, slots[1:], strict=False))
    assert engine.function(st).size1_in(0) == engine.size(st) == slots[-1].stop
    # the contact ports, in the generated order (q̇_c, ν0 implied by the maneuver)
    ports = _loader.load("contact_prescribed").inputs
    want = [(n, s) for n, s, _ in ports if n not in ("qdot_c", "nu0")]
    got = [(s.name, s.shape) for s in slots[: len(want)]]
    assert got == [
        (n, (() if s == (1, 1) else (s[0],) if s[1] == 1 else tuple(s))) for n, s in want
    ]
    records = _loader.load("contact_prescribed").in_ports
    for s, port in zip(
        slots, [p for p in records if p.name not in ("qdot_c", "nu0")], strict=False
    ):
        assert (s.description, s.unit) == (port.description, port.unit)
    names = [s.name for s in slots]
    assert names.count("force[1].k_rate") == 1 and names[-1] == "latch_point"
    assert all(s.unit for s in slots)
    # a contact-only structure takes the prescriptions
    only = [s.name for s in engine.layout(engine.Structure("prescribed"))]
    assert only[-2:] == ["qdot_c", "nu0"]
    assert "nu0" not in [s.name for s in engine.layout(engine.Structure("torque-free"))]


def test_pack_values_lays_out_every_slot():
    sc = Scenario.from_dict(
        ind.random_scenario(np.random.default_rng(3), "minimum-jerk", "constant-rate")
    )
    st = engine.structure(sc)
    p = engine.pack(sc)
    by_slot = {s.name: p[s.start : s.stop].reshape(s.shape) for s in engine.layout(st)}
    np.testing.assert_array_equal(engine.pack_values(st, by_slot), p)
    P = engine.pack_values(st, {k: np.stack([v, v]) for k, v in by_slot.items()}, 2)
    np.testing.assert_array_equal(P, np.stack([p, p]))
    L = {s.name: s for s in engine.layout(st)}
    np.testing.assert_array_equal(p[L["I"].start : L["I"].stop], sc.main.inertia.reshape(9))
    k = L["force[1].k_attitude"].start
    assert p[k] == sc.maneuver.forces[1].k_attitude


def test_docs_show_the_layout_and_outputs_of_the_code():
    text = DOC.read_text()
    assert engine.document_tables(text) == text, (
        "docs/engine.md is stale: run python -m docking.engine.api docs/engine.md"
    )
    assert engine.layout_markdown(engine.REFERENCE) in text
    for name in engine.output_names(engine.REFERENCE):
        assert f"`{name}`" in text


# --------------------------------------------------------------------------
# physics: the engine against the independent formulation


@pytest.mark.parametrize(
    "profiles", [("constant-velocity", "constant-rate"), ("minimum-jerk", "minimum-jerk")]
)
def test_engine_matches_two_free_bodies_with_forces_and_gravity(profiles):
    rng = np.random.default_rng(77 + len(profiles[0]))
    d = ind.random_scenario(rng, *profiles, n_forces=2, gravity=True, samples=SAMPLES)
    sc = Scenario.from_dict(d)
    st = engine.structure(sc)
    assert st.n_forces == 2 and st.latch
    p = engine.pack(sc)
    res = engine.unpack(st, engine.function(st)(p=p), p)  # the raw function, the VM
    ref = ind.simulate(ind.from_scenario(d), samples=SAMPLES, rtol=1e-12, atol=1e-15)
    assert _rel(res["contact"]["impulse"], ref["contact"]["impulse"]) < TOL
    assert _rel(res["contact"]["Omega0"], ref["contact"]["Omega0"]) < TOL
    m = res["maneuver"]
    assert _rel(m["Omega"], ref["Omega"]) < TOL
    assert np.max(np.abs(m["attitude"] - ref["attitude"])) < TOL
    assert _rel(m["VC_T"], ind.qmat(ref["attitude"][-1]).T @ ref["VC"][-1]) < TOL
    la = res["latch"]
    scale = d["rendezvous"]["mass"] * 0.01  # m times 1 cm/s (minimum-jerk: no latch impulse)
    assert _rel(la["impulse"], ref["latch"]["impulse"], scale) < TOL
    assert _rel(la["OmegaC_T"], ref["latch"]["OmegaC_T"]) < TOL
    # simulate() is this function at N = 1
    r = simulate(sc)
    np.testing.assert_array_equal(r.latch.impulse, la["impulse"])
    np.testing.assert_array_equal(r.maneuver.Omega, m["Omega"])


def test_engine_is_differentiable_end_to_end():
    d = builtin_dict("idss-3d")
    d["maneuver"].update(samples=21, rtol=1e-10, translation="constant-velocity")
    d["maneuver"]["rotation"] = "constant-rate"
    d["maneuver"]["force"] = [
        {
            "lever_arm": [-8, 2, 0],
            "direction": [0, 0, 1],
            "axis": [0, 1, 0],
            "k_attitude": 2e3,
            "k_rate": 8e4,
        }
    ]
    d["maneuver"]["gravity"] = [0.0, 0.0, -0.5]
    sc = Scenario.from_dict(d)
    st = engine.structure(sc)
    p0 = engine.pack(sc)
    f = engine.function(st, outputs=["latch_impulse"])
    p = ca.MX.sym("p", engine.size(st))
    J = np.asarray(ca.Function("J", [p], [ca.jacobian(f(p), p)])(p0))
    L = {s.name: s for s in engine.layout(st)}

    def g(q):
        return np.asarray(f(q)).ravel()

    overall = float(np.max(np.abs(J)))
    for name in ("M", "T", "force[0].k_rate", "u0", "g"):
        k = L[name].start + (1 if L[name].size == 3 else 0)
        h = 1e-5 * max(1.0, abs(p0[k]))
        e = np.zeros_like(p0)
        e[k] = h
        fd = (g(p0 + e) - g(p0 - e)) / (2 * h)
        # finite differences through an adaptive integrator carry its error / h
        scale = max(float(np.max(np.abs(fd))), float(np.max(np.abs(J[:, k]))))
        assert np.max(np.abs(J[:, k] - fd)) < 1e-5 * scale + 1e-7 * overall, name


# --------------------------------------------------------------------------
# one engine for every entry point

DISPERSIONS = """
[dispersions]
"rendezvous.velocity" = { distribution = "normal", sigma = [0.01, 0.005, 0.005] }
"rendezvous.attitude" = { distribution = "rotation", max_angle = 0.03 }
"rendezvous.inertia" = { distribution = "normal", sigma = [500, 500, 500], max_angle = 0.02 }
"main.mass" = { distribution = "uniform", low = 58000, high = 62000 }
"latch.main_point" = { distribution = "normal", sigma = 0.01 }
"""


@pytest.mark.usefixtures("compiled_cache")
def test_simulate_and_sweep_give_bit_identical_records(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(loaded_idss_text() + DISPERSIONS)
    spec = sw.load_spec(path, seed=5)
    rec = sw.run_chunk(spec, 10, 16)
    spec_inputs = [k for k in rec if k.split(".")[0] in ("main", "rendezvous", "contact", "latch")]
    for j, k in enumerate(range(10, 16)):
        r = simulate(sw.dispersed_scenario(spec, k))
        m = r.maneuver
        want = {
            "theta_T": np.linalg.norm(m.rotation_vector[-1]),
            "peak_mechanism_force": np.linalg.norm(m.mechanism_force, axis=1).max(),
            "peak_mechanism_torque": np.linalg.norm(m.mechanism_torque, axis=1).max(),
            "contact_energy_loss": r.contact.energy_loss,
            "latch_energy_loss": r.latch.energy_loss,
        }
        for name, vec in (
            ("contact_impulse", r.contact.impulse),
            ("contact_torque", r.contact.torque),
            ("latch_impulse", r.latch.impulse),
            ("latch_torque", r.latch.torque),
            ("final_rate", r.latch.OmegaC_T),
        ):
            want[name] = np.linalg.norm(vec)
            for a, x in zip("xyz", vec, strict=True):
                want[f"{name}.{a}"] = x
        # No [port]: the port point is this sample's (dispersed) latch.main_point.
        r_p, nominal_p = r.scenario.latch.main_point, spec.scenario["latch"]["main_point"]
        assert np.max(np.abs(r_p - nominal_p)) > 1e-4
        for point, same in ((r_p, True), (nominal_p, False)):
            moment = np.linalg.norm(m.mechanism_torque - np.cross(point, m.mechanism_force), axis=1)
            assert (abs(rec["peak_port_moment"][j] / moment.max() - 1) < 1e-12) == same, k
        assert rec["peak_port_force"][j] == rec["peak_mechanism_force"][j]  # identity attitude
        assert "peak_control_force" not in rec  # free drift: no control forces
        want["peak_port_force"] = want["peak_mechanism_force"]
        mine = sw.records(r)  # the sweep's reductions, applied to simulate()'s arrays
        assert set(mine) == set(rec) - {"sample"} - set(spec_inputs)
        assert set(sw.OUTPUTS) - set(mine) == {
            "peak_control_force",
            *schema.IMPACT_COLUMNS,
            *schema.CAPTURE_COLUMNS,
        }
        for name in ("peak_port_moment",):
            assert rec[name][j] == mine[name][0], (name, k)
        for name, x in want.items():
            assert rec[name][j] == mine[name][0], (name, k)
            if "." in name:  # components: simulate()'s own numbers
                assert rec[name][j] == x, (name, k)


def test_contact_only_scenario_runs_through_the_engine():
    d = builtin_dict("paper-example-2")
    d.pop("maneuver", None)
    d.pop("latch", None)
    d["contact"].setdefault("relative_velocity", [0.1, 0.0, 0.0])
    d["contact"].setdefault("relative_angular_velocity", [0.0, 0.0, 0.01])
    sc = Scenario.from_dict(d)
    st = engine.structure(sc)
    assert not st.maneuver
    r = simulate(sc)
    ct = sc.contact
    ref = contact(
        sc.main,
        sc.rendezvous,
        main_point=ct.main_point,
        rendezvous_point=ct.rendezvous_point,
        relative_velocity=ct.relative_velocity,
        relative_angular_velocity=ct.relative_angular_velocity,
        model=ct.model,
    )
    assert _rel(r.contact.impulse, ref.impulse) < 1e-14


# --------------------------------------------------------------------------
# results out of range name their inputs (issue 9, item 3)


def _vehicles():
    main = Vehicle(
        mass=5000.0, inertia=np.diag([12e3, 15e3, 20e3]), velocity=[0.2, 0, 0], name="main"
    )
    rdv = Vehicle(
        mass=1000.0,
        inertia=np.diag([900, 1200, 1500]),
        velocity=[0.25, 0.01, 0],
        angular_velocity=[0, 0, 0.003],
        name="rendezvous",
    )
    return main, rdv


def test_contact_names_a_huge_relative_velocity():
    main, rdv = _vehicles()
    kw = dict(
        main_point=[-3, 0, 0], rendezvous_point=[2, 0, 0], relative_angular_velocity=[0, 0, -0.02]
    )
    with pytest.raises(InputError) as e:
        contact(main, rdv, relative_velocity=[1e200, 0, 0], **kw)
    assert e.value.field == "relative_velocity" and "1e+200" in str(e.value)
    # in a batch, the case is named
    rv = np.zeros((5, 3))
    rv[3] = [0, 1e200, 0]
    with pytest.raises(InputError, match=r"case 3"):
        contact(main, rdv, relative_velocity=rv, **kw)


def test_torque_free_contact_with_a_vanishing_principal_moment_is_finite_and_its_limit():
    """A rendezvous body of (almost) no inertia: the stable arrangement (issue 9)
    gives the finite limit, where the old cofactor form overflowed.  The limit
    is the same for 1e-320 and 1e-300, conserves linear momentum, and keeps the
    appendix's zero contact torque."""
    main, _ = _vehicles()
    res = {}
    for moment in (1e-320, 1e-300):
        tiny = Vehicle(
            mass=1000.0,
            inertia=np.diag([moment] * 3),
            velocity=[0.1, 0.02, 0.0],
            angular_velocity=[0.0, 0.0, 0.01],
            name="rendezvous",
        )
        r = contact(
            main,
            tiny,
            main_point=[-3, 0.5, 0],
            rendezvous_point=[2, 0.7, 0.2],
            relative_velocity=[0.0, 0.0, 0.0],
            model="torque-free",
        )
        for name in ("V0", "v0", "Omega0", "omega0", "impulse"):
            assert np.all(np.isfinite(getattr(r, name))), name
        assert np.all(r.torque == 0.0)
        before = main.mass * main.velocity + tiny.mass * tiny.velocity
        after = main.mass * r.V0 + tiny.mass * r.v0
        np.testing.assert_allclose(after, before, rtol=1e-13, atol=1e-13)
        res[moment] = r
    for name in ("V0", "v0", "Omega0", "omega0", "impulse"):
        np.testing.assert_allclose(
            getattr(res[1e-320], name), getattr(res[1e-300], name), rtol=1e-12, atol=1e-15
        )


def test_latch_names_a_huge_relative_velocity():
    main, rdv = _vehicles()
    with pytest.raises(InputError) as e:
        latch(
            main,
            rdv,
            relative_attitude=np.eye(3),
            q=[5.0, 0, 0],
            qdot_rel=[0, 1e200, 0],
            nu=[0, 0, 0],
            Omega_T=[0, 0, 0.1],
            VC_T=[0, 0, 0],
            latch_point=[-3, 0, 0],
        )
    assert e.value.field == "qdot_rel" and "1e+200" in str(e.value)


def test_simulate_names_the_scenario_key_out_of_range():
    d = builtin_dict("idss-3d")
    d["rendezvous"]["velocity"] = [1e200, 0.0, 0.0]
    with pytest.raises(InputError) as e:
        simulate(Scenario.from_dict(d))
    assert e.value.field == "rendezvous.velocity"


def test_builtins_run_through_the_engine():
    for name in ("paper-example-1", "paper-example-2", "idss-3d"):
        assert engine.supports(builtin(name))


def test_generated_ports_carry_their_unit_and_frame_as_data():
    """Every port of every generated function states its SI unit and its axes
    as fields (no "[unit]" left in the prose), and the engine's slots take
    their units from them."""
    from docking.engine import loader

    for name in loader.manifest()["functions"]:
        gen = loader.ports(name)
        for port in (*gen.in_ports, *gen.out_ports):
            assert port.unit and "[" not in port.unit and "," not in port.unit, (name, port)
            assert not port.description.rstrip().endswith(f"[{port.unit}]"), (name, port)
            if port.shape == (1, 1):
                assert port.frame == "", (name, port)  # a scalar has no axes
    contact = loader.ports("contact_prescribed")
    # units by dimensional analysis: an impulse is N s, a torque impulse N m s
    assert (contact.port("impulse").unit, contact.port("torque").unit) == ("N s", "N m s")
    assert contact.port("impulse").frame == "main axes at contact"
    assert contact.port("i").frame == "rendezvous axes"
    assert contact.port("C").frame == "rendezvous axes -> main axes"
    assert loader.ports("latch").port("impulse").frame == "main axes at T"
    assert loader.ports("maneuver_rates").port("Omega").frame == "main axes at t"
    slots = {s.name: s for s in engine.layout(engine.REFERENCE)}
    assert (slots["M"].unit, slots["I"].unit, slots["g"].unit) == ("kg", "kg m^2", "m/s^2")
    assert slots["latch_point"].unit == "m"
