"""Compliant contact (issue 22), the core: conservation over multi-bump runs,
the guides' geometry against direct formulas, and the input errors.

The cross-check against an independent scipy formulation is
tests/test_compliant_*.py's (written without this code).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import docking
from docking.engine import loader
from docking.model.rotations import quaternion_matrix_np
from docking.phases import compliant as cp
from docking.phases import compliant_equations as ce
from docking.phases import compliant_integration as ci

FLIP = np.diag([-1.0, -1.0, 1.0])  # m's probe axis (+x of m) points along -x of M


def _spd(rng, scale):
    A = rng.normal(size=(3, 3)) * 0.15
    return scale * (np.eye(3) + (A + A.T) / 2 + np.diag(rng.uniform(0, 0.5, 3)))


def case(seed: int, *, damping=3.0e3, friction=0.1, restitution=None, plane=True):
    """A probe-drogue approach, offset and tumbling a little: several bumps."""
    rng = np.random.default_rng(seed)
    main = docking.Vehicle(
        2.0e4,
        _spd(rng, 6.0e4),
        velocity=rng.normal(size=3) * 0.002,
        angular_velocity=rng.normal(size=3) * 2e-4,
        name="main",
    )
    rdv = docking.Vehicle(
        7.0e3,
        _spd(rng, 1.5e4),
        velocity=np.array([-0.1, -0.02, 0.0]) + rng.normal(size=3) * 0.003,
        angular_velocity=rng.normal(size=3) * 5e-4,
        attitude=FLIP,
        name="rendezvous",
    )
    guides = [
        dict(shape="cone", point=[9.3, 0.0, 0.0], axis=[1.0, 0.0, 0.0], half_angle_deg=30.0,
             length=0.6),
    ]  # fmt: skip
    if plane:
        guides.append(dict(shape="plane", point=[9.3, 0.0, -0.4], axis=[0.0, 0.0, 1.0]))
    kw = dict(
        position=[12.5, 0.1, 0.02] + rng.normal(size=3) * [0, 0.01, 0.01],
        probes=[dict(center=[2.6, 0.0, 0.0], radius=0.05), dict(center=[2.0, 0.0, -0.3],
                                                                  radius=0.04)],
        guides=guides,
        capture=dict(point=[9.4, 0.0, 0.0], radius=0.01, max_speed=0.02),
        stiffness=2.0e5,
        damping=damping,
        restitution=restitution,
        friction=friction,
        friction_velocity=1e-3,
        duration=12.0,
    )  # fmt: skip
    return main, rdv, kw


def momenta(main, rdv, final, origin):
    """Linear momentum and angular momentum about an inertial point (inertial)."""
    M, m = float(main.mass), float(rdv.mass)
    P = M * final["main_velocity"] + m * final["rendezvous_velocity"]
    CM, Cm = final["main_attitude"], final["rendezvous_attitude"]
    H = (
        np.cross(final["main_position"] - origin, M * final["main_velocity"])
        + CM @ (np.asarray(main.inertia) @ final["main_angular_velocity"])
        + np.cross(final["rendezvous_position"] - origin, m * final["rendezvous_velocity"])
        + Cm @ (np.asarray(rdv.inertia) @ final["rendezvous_angular_velocity"])
    )
    return P, H


def initial_final(main, rdv, kw):
    C = np.asarray(rdv.attitude)
    return {
        "main_position": np.zeros(3),
        "main_velocity": np.asarray(main.velocity, dtype=float),
        "main_attitude": np.eye(3),
        "main_angular_velocity": np.asarray(main.angular_velocity, dtype=float),
        "rendezvous_position": np.asarray(kw["position"], dtype=float),
        "rendezvous_velocity": np.asarray(rdv.velocity, dtype=float),
        "rendezvous_attitude": C,
        "rendezvous_angular_velocity": C.T @ np.asarray(rdv.angular_velocity, dtype=float),
    }


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_momenta_conserved_over_bumps(seed):
    main, rdv, kw = case(seed)
    res = docking.capture(main, rdv, **kw)
    assert res.bumps >= 2, res.episodes
    origin = np.random.default_rng(seed + 100).normal(size=3) * 20
    P0, H0 = momenta(main, rdv, initial_final(main, rdv, kw), origin)
    P1, H1 = momenta(main, rdv, res.final, origin)
    assert np.linalg.norm(P1 - P0) <= 1e-10 * np.linalg.norm(P0)
    assert np.linalg.norm(H1 - H0) <= 1e-10 * np.linalg.norm(H0)
    # the episodes' impulses on M are M's change of momentum (only contact forces act)
    J = sum((e.impulse_on_main for e in res.episodes), np.zeros(3))
    dP = float(main.mass) * (res.final["main_velocity"] - np.asarray(main.velocity))
    assert np.linalg.norm(J - dP) <= 1e-9 * max(np.linalg.norm(dP), 1e-12)
    for e in res.episodes:
        assert e.peak_normal_force > 0
        assert np.isnan(e.end) or e.end > e.start
    assert res.peak_contact_force >= max(e.peak_normal_force for e in res.episodes) * (1 - 1e-12)


def _energy_run(seed, damping, friction):
    main, rdv, kw = case(seed, damping=damping, friction=friction)
    z = cp.validate(main, rdv, kw["position"], kw["probes"], kw["guides"], kw["capture"],
                    kw["stiffness"], damping, None, friction, kw["friction_velocity"],
                    kw["duration"])  # fmt: skip
    st = ce.Structure(len(z["rho"]), z["shapes"])
    params = ce.pack_params(
        st, float(main.mass), main.inertia, float(rdv.mass), rdv.inertia, z["rho"],
        z["radius"], z["point"], z["axis"], z["half_angle"], z["length"], z["k"],
        np.full(st.pairs, z["c"]), z["mu"], z["v_s"], z["cap_point"], z["cap_radius"],
        z["cap_speed"],
    )  # fmt: skip
    y0 = cp.initial_state(main, rdv, z["position"], st.pairs)
    run = ci.integrate(st, y0, params, z["duration"], z["mu"])
    _, outputs = ce.functions(st)
    E = []
    for y in run.states:
        ev = np.asarray(outputs(y, params, np.zeros(2 * st.pairs))[0]).ravel()
        contact, _ = ci.EventIndex(st).bits(ev, z["mu"])
        gaps = ev[: len(ce.PAIR_EVENTS) * st.pairs : len(ce.PAIR_EVENTS)]
        spring = 0.5 * z["k"] * float(np.sum(gaps[contact] ** 2))
        T = 0.5 * float(main.mass) * y[3:6] @ y[3:6] + 0.5 * y[10:13] @ main.inertia @ y[10:13]
        T += 0.5 * float(rdv.mass) * y[16:19] @ y[16:19] + 0.5 * y[23:26] @ rdv.inertia @ y[23:26]
        E.append(T + spring)
    return run, np.array(E)


def test_energy_never_increases():
    run, E = _energy_run(4, 3.0e3, 0.1)
    assert len(run.episodes) >= 2
    assert np.all(np.diff(E) <= 1e-10 * E[0])
    assert E[-1] < E[0] * (1 - 1e-3)  # the bumps dissipate


def test_energy_conserved_without_damping_and_friction():
    run, E = _energy_run(5, 0.0, 0.0)
    assert len(run.episodes) >= 2
    assert np.max(np.abs(E - E[0])) <= 1e-9 * E[0]


# --------------------------------------------------------------------------
# Geometry against direct formulas


def _cone_distance(c, apex, axis, alpha):
    """Inward distance to the cone's surface from the angle to the axis."""
    d = c - apex
    dn = np.linalg.norm(d)
    beta = math.acos(np.clip(d @ axis / dn, -1, 1))
    return dn * math.sin(alpha - beta)


def _grad(f, c, h=1e-6):
    return np.array([(f(c + h * e) - f(c - h * e)) / (2 * h) for e in np.eye(3)])


@pytest.mark.parametrize("seed", range(5))
def test_cone_gap_against_direct_formula(seed):
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    e = axis / np.linalg.norm(axis)
    apex = rng.normal(size=3)
    alpha = rng.uniform(0.2, 1.3)
    r = rng.uniform(0.01, 0.1)
    s = rng.uniform(0.2, 1.0)
    t1 = np.cross(e, rng.normal(size=3))
    t1 /= np.linalg.norm(t1)
    c = apex + s * e + t1 * s * math.tan(alpha) * rng.uniform(0.1, 0.95)
    w = rng.normal(size=3)
    fn = loader.load("compliant_gap_cone").function
    out = fn.call(dict(center=c, center_velocity=w, radius=r, apex=apex, axis=axis * 3.0,
                       half_angle=alpha, length=2.0, epsilon=1e-150))  # fmt: skip
    g = float(out["gap"])
    dist = _cone_distance(c, apex, e, alpha)
    assert g == pytest.approx(dist - r, abs=1e-12)
    n = np.asarray(out["normal"]).ravel()
    grad = _grad(lambda x: _cone_distance(x, apex, e, alpha), c)
    assert np.allclose(n, grad, atol=1e-7)
    assert float(out["gap_rate"]) == pytest.approx(grad @ w, abs=1e-7)
    assert np.allclose(np.asarray(out["contact_point"]).ravel(), c - r * n, atol=1e-14)
    assert float(out["axial_from_apex"]) == pytest.approx((c - apex) @ e, abs=1e-12)
    assert float(out["axial_to_mouth"]) == pytest.approx(2.0 * math.cos(alpha) - s, abs=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_plane_gap_against_direct_formula(seed):
    rng = np.random.default_rng(seed)
    c, w, p, a = (rng.normal(size=3) for _ in range(4))
    r = 0.05
    out = loader.load("compliant_gap_plane").function.call(
        dict(center=c, center_velocity=w, radius=r, point=p, axis=a)
    )
    n = a / np.linalg.norm(a)
    assert float(out["gap"]) == pytest.approx((c - p) @ n - r, abs=1e-13)
    assert float(out["gap_rate"]) == pytest.approx(w @ n, abs=1e-13)
    assert np.allclose(np.asarray(out["contact_point"]).ravel(), c - r * n, atol=1e-14)


def test_probe_state_against_direct_formula():
    rng = np.random.default_rng(7)
    q1, q2 = rng.normal(size=4), rng.normal(size=4)
    q1, q2 = q1 / np.linalg.norm(q1), q2 / np.linalg.norm(q2)
    R, V, Om, r, v, om, rho = (rng.normal(size=3) for _ in range(7))
    out = loader.load("compliant_probe_state").function.call(
        dict(R=R, V=V, Q=q1, Omega=Om, r=r, v=v, q=q2, omega=om, rho=rho)
    )
    CM, Cm = quaternion_matrix_np(q1), quaternion_matrix_np(q2)
    x = r + Cm @ rho
    vx = v + np.cross(Cm @ om, Cm @ rho)
    assert np.allclose(np.asarray(out["center"]).ravel(), CM.T @ (x - R), atol=1e-13)
    # relative to M's frame: M's point there moves with V + (CM Omega) x (x - R)
    rel = CM.T @ (vx - V - np.cross(CM @ Om, x - R))
    assert np.allclose(np.asarray(out["center_velocity"]).ravel(), rel, atol=1e-13)


# --------------------------------------------------------------------------
# Results and input errors


def test_result_shapes_and_dict():
    main, rdv, kw = case(1)
    res = docking.capture(main, rdv, **kw, samples=51)
    assert res.time.shape == (51,)
    assert res.probe_centers.shape == (51, 2, 3)
    assert res.contact_force.shape == (51, 3)
    assert res.contact_moment.shape == (51, 3)
    assert res.main_angular_velocity.shape == (51, 3)
    assert res.time[0] == 0 and res.time[-1] == pytest.approx(res.t_end)
    d = res.to_dict()
    assert d["bumps"] == res.bumps and len(d["episodes"]) == res.bumps
    assert res.captured == (not math.isnan(res.t_capture))
    # the probe centres at t = 0 are those of the inputs
    c0 = np.asarray(kw["position"]) + FLIP @ np.asarray(kw["probes"][0]["center"])
    assert np.allclose(res.probe_centers[0, 0], c0, atol=1e-12)


def test_the_virtual_machine_gives_the_compiled_numbers():
    """The step, outputs, interpolant and root searches on CasADi's VM
    (``compiled=False``: the same graphs, SX pieces called from the MX step)
    give the compiled libraries' numbers bit for bit: two probes, two guides,
    restitution (a damping set at each onset), friction, several bumps."""
    main, rdv, kw = case(2, damping=None, restitution=0.6)
    vm = docking.capture(main, rdv, **kw, samples=41, compiled=False)
    cc = docking.capture(main, rdv, **kw, samples=41)
    assert vm.bumps >= 2 and vm.bumps == cc.bumps
    assert (vm.captured, vm.t_end, vm.peak_contact_force) == (
        cc.captured, cc.t_end, cc.peak_contact_force,
    )  # fmt: skip
    for a, b in zip(vm.episodes, cc.episodes, strict=True):
        assert (a.probe, a.guide, a.start, a.peak_normal_force) == (
            b.probe, b.guide, b.start, b.peak_normal_force,
        )  # fmt: skip
        assert np.array_equal(a.end, b.end, equal_nan=True)
        assert np.array_equal(a.impulse_on_main, b.impulse_on_main)
    for key, value in cc.final.items():
        assert np.array_equal(vm.final[key], value), key
    for name in ("time", "probe_centers", "contact_force", "contact_moment"):
        assert np.array_equal(getattr(vm, name), getattr(cc, name)), name


def _bad(**change):
    main, rdv, kw = case(1)
    kw = {**kw, **change}
    return main, rdv, kw


def _guide(**change):
    g = dict(shape="cone", point=[9.3, 0, 0], axis=[1.0, 0, 0], half_angle_deg=30.0, length=0.6)
    return [{**g, **change}]


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (dict(position=None), "rendezvous.position"),
        (dict(position=[1.0, 2.0]), "rendezvous.position"),
        (dict(position=[np.nan, 0, 0]), "rendezvous.position"),
        (dict(stiffness=0.0), "contact.stiffness"),
        (dict(stiffness=-1.0), "contact.stiffness"),
        (dict(damping=-1.0), "contact.damping"),
        (dict(damping=10.0, restitution=0.5), "contact.damping"),
        (dict(damping=None, restitution=None), "contact.damping"),
        (dict(damping=None, restitution=1.5), "contact.restitution"),
        (dict(friction=-0.1), "contact.friction"),
        (dict(friction_velocity=0.0), "contact.friction_velocity"),
        (dict(duration=0.0), "contact.duration"),
        (dict(guides=_guide(axis=[0.0, 0.0, 0.0])), "contact.guide[0].axis"),
        (dict(guides=_guide(half_angle_deg=0.0)), "contact.guide[0].half_angle_deg"),
        (dict(guides=_guide(half_angle_deg=90.0)), "contact.guide[0].half_angle_deg"),
        (dict(guides=_guide(length=-1.0)), "contact.guide[0].length"),
        (dict(guides=_guide(shape="sphere")), "contact.guide[0].shape"),
        (dict(guides=_guide(point=[1.0, np.inf, 0])), "contact.guide[0].point"),
        (dict(probes=[dict(center=[2.6, 0, 0], radius=0.0)]), "contact.probe[0].radius"),
        (dict(probes=[dict(radius=0.05)]), "contact.probe[0].center"),
        (dict(probes=[]), "contact.probe"),
        (dict(capture=dict(point=[9.4, 0, 0], radius=0.01)), "contact.capture.max_speed"),
        # a probe that starts behind the funnel's wall: inside the guide
        (dict(position=[12.2, 0.4, 0.0]), "contact.probe[0]"),
    ],
)
def test_bad_input_names_the_key(change, field):
    main, rdv, kw = _bad(**change)
    with pytest.raises(docking.InputError) as info:
        docking.capture(main, rdv, **kw)
    assert info.value.field == field


def test_chain_after_capture_is_the_torque_free_socket_contact():
    from docking.io.scenario import Scenario, builtin
    from docking.phases.simulate import after_capture, simulate

    main, rdv, kw = case(1)
    kw["capture"] = dict(point=[9.4, 0.0, 0.0], radius=0.03, max_speed=0.08)
    cap = docking.capture(main, rdv, **kw)
    assert cap.captured and cap.bumps >= 2
    base = builtin("torque-free-capture")
    sc = Scenario(main=main, rendezvous=rdv, contact=base.contact, maneuver=base.maneuver,
                  latch=base.latch)  # fmt: skip
    inner = after_capture(sc, cap, kw)
    res = simulate(inner)
    c = res.contact
    M, m = float(main.mass), float(rdv.mass)
    mm, rr = inner.main, inner.rendezvous
    # momentum of the pair across the capture impulse, in main axes at capture
    assert np.allclose(M * c.V0 + m * c.v0, M * mm.velocity + m * rr.velocity, atol=1e-9)
    # the socket points move together after it (a ball joint)
    rho = np.asarray(rr.attitude) @ np.asarray(kw["probes"][cap.capture_probe]["center"])
    p_main = np.asarray(kw["capture"]["point"])
    rel = c.v0 + np.cross(c.omega0, rho) - c.V0 - np.cross(c.Omega0, p_main)
    # (rho: from m's mass centre; the contact's rendezvous_point is the probe centre)
    assert np.linalg.norm(rel) <= 1e-9
    assert res.maneuver is not None and res.latch is not None
    # the state handed over is the capture's, in M's main axes at capture
    CM = cap.final["main_attitude"]
    assert np.allclose(mm.velocity, CM.T @ cap.final["main_velocity"], atol=1e-14)
