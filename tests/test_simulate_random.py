"""Random 3-D dockings against an independent formulation (independent/__init__.py).

The runtime (generated closed forms of Eqs. 1-33, prescribed motion by AD,
CasADi integration) is compared with two free rigid bodies held by an unknown
constraint wrench, integrated with scipy, and with latch and contact solved as
plain linear systems of momentum balances.  Plus conservation laws.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

import independent as ind
from docking.io.scenario import Scenario, builtin, builtin_dict
from docking.phases.maneuver import integrate
from docking.phases.simulate import simulate

TOL = 1e-8
SAMPLES = 41
PROFILES = [
    ("constant-velocity", "constant-rate"),
    ("minimum-jerk", "minimum-jerk"),
    ("constant-velocity", "minimum-jerk"),
    ("minimum-jerk", "constant-rate"),
]


def _rel(got, want, floor=0.0) -> float:
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    return float(np.max(np.abs(got - want)) / max(np.max(np.abs(want)), floor))


def _impulse_scale(d: dict) -> float:
    """A natural impulse scale: m times 1 cm/s."""
    return d["rendezvous"]["mass"] * 0.01


@pytest.fixture(scope="module", params=range(len(PROFILES)), ids=["-".join(p) for p in PROFILES])
def case(request):
    k = request.param
    rng = np.random.default_rng(2024 + k)
    d = ind.random_scenario(rng, *PROFILES[k], n_forces=2, gravity=True, samples=SAMPLES)
    ref = ind.simulate(ind.from_scenario(d), samples=SAMPLES, rtol=1e-12, atol=1e-15)
    return d, ref, simulate(Scenario.from_dict(d))


def test_random_maneuver_matches_two_free_bodies(case):
    d, ref, res = case
    assert ref["C_drift"] < 1e-10  # the reference kept the prescribed relative attitude
    assert _rel(res.contact.Omega0, ref["contact"]["Omega0"]) < TOL
    assert _rel(res.maneuver.Omega, ref["Omega"]) < TOL
    assert np.max(np.abs(res.maneuver.attitude - ref["attitude"])) < TOL
    assert _rel(res.maneuver.rotation_vector, ref["rotation_vector"]) < TOL
    VC_T = ind.qmat(ref["attitude"][-1]).T @ ref["VC"][-1]
    assert _rel(res.maneuver.VC_T, VC_T) < TOL


def test_random_mechanism_loads_and_forces_match_constraint_wrench(case):
    """The mechanism's force and torque on M are the reference's constraint wrench."""
    _, ref, res = case
    mv = res.maneuver
    assert _rel(mv.control_force, ref["control_force"]) < TOL
    assert _rel(mv.mechanism_force, ref["mechanism_force"]) < TOL
    assert _rel(mv.mechanism_torque, ref["mechanism_torque"]) < TOL


def test_random_latch_matches_momentum_balances(case):
    d, ref, res = case
    scale = _impulse_scale(d)
    assert _rel(res.latch.impulse, ref["latch"]["impulse"], scale) < TOL
    assert _rel(res.latch.torque, ref["latch"]["torque"], scale) < TOL
    assert _rel(res.latch.OmegaC_T, ref["latch"]["OmegaC_T"]) < TOL
    assert _rel(res.latch.U_T, ref["latch"]["U_T"]) < TOL


def test_random_latch_conserves_momentum_and_dissipates(case):
    d, _, res = case
    sc, mv, la = res.scenario, res.maneuver, res.latch
    M, m = float(sc.main.mass), float(sc.rendezvous.mass)
    I, C, q = sc.main.inertia, mv.C[-1], mv.q[-1]
    iM = C @ sc.rendezvous.inertia @ C.T
    Om, om = mv.Omega_T, mv.Omega_T + mv.nu[-1]
    V, v = la.V_T, la.V_T + la.qdot_T
    U, Oc = la.U_T, la.OmegaC_T
    u = U + np.cross(Oc, q)
    # linear momentum, and angular momentum about M's mass centre (any point will do)
    p0, p1 = M * V + m * v, M * U + m * u
    assert _rel(p1, p0, m * 0.1) < 1e-12
    h0 = I @ Om + iM @ om + m * np.cross(q, v)
    h1 = (I + iM) @ Oc + m * np.cross(q, u)
    assert _rel(h1, h0) < 1e-12
    # energy_loss is the kinetic energy difference, and it is not negative
    ke0 = 0.5 * (M * V @ V + m * v @ v + Om @ I @ Om + om @ iM @ om)
    ke1 = 0.5 * (M * U @ U + m * u @ u + Oc @ (I + iM) @ Oc)
    assert abs(float(la.energy_loss) - (ke0 - ke1)) < 1e-9 * ke0
    assert float(la.energy_loss) > -1e-9 * ke0
    # M alone, Eqs. (30) and (32)
    assert _rel(M * V + la.impulse, M * U, m * 0.1) < 1e-12
    PL = -sc.latch.main_point
    assert _rel(I @ Om + np.cross(la.impulse, PL) + la.torque, I @ Oc, np.abs(I @ Om).max()) < 1e-10


def test_minimum_jerk_latch_needs_no_impulse():
    """Zero relative rates at T (minimum-jerk in both) -> zero latch impulse and torque."""
    rng = np.random.default_rng(77)
    d = ind.random_scenario(rng, "minimum-jerk", "minimum-jerk", n_forces=2, samples=11)
    res = simulate(Scenario.from_dict(d))
    assert np.abs(res.maneuver.qdot_rel[-1]).max() < 1e-15
    assert np.abs(res.maneuver.nu[-1]).max() < 1e-15
    scale = _impulse_scale(d)
    assert np.abs(res.latch.impulse).max() < 1e-12 * scale
    assert np.abs(res.latch.torque).max() < 1e-12 * scale * 10
    assert abs(float(res.latch.energy_loss)) < 1e-12 * scale
    assert _rel(res.latch.OmegaC_T, res.maneuver.Omega_T) < 1e-12


@pytest.fixture(scope="module")
def force_free():
    rng = np.random.default_rng(99)
    d = ind.random_scenario(rng, "constant-velocity", "constant-rate", n_forces=0, samples=SAMPLES)
    return d, Scenario.from_dict(d)


def test_force_free_first_integral_matches_two_free_bodies(force_free):
    d, sc = force_free
    ref = ind.simulate(ind.from_scenario(d), samples=SAMPLES, rtol=1e-12, atol=1e-15)
    res = simulate(sc)
    assert _rel(res.maneuver.Omega, ref["Omega"]) < TOL
    assert np.max(np.abs(res.maneuver.attitude - ref["attitude"])) < TOL
    assert _rel(res.latch.impulse, ref["latch"]["impulse"], _impulse_scale(d)) < TOL
    assert _rel(res.latch.torque, ref["latch"]["torque"], _impulse_scale(d)) < TOL


def test_force_free_rates_conserve_hc(force_free):
    """Eq. (16) integrated for Ω̇ keeps h^c constant in inertial axes (Eq. 17)."""
    _, sc = force_free
    c = simulate(sc).contact
    M, m = float(sc.main.mass), float(sc.rendezvous.mass)
    kw = dict(
        main_mass=M,
        main_inertia=sc.main.inertia,
        rendezvous_mass=m,
        rendezvous_inertia=sc.rendezvous.inertia,
        Omega0=c.Omega0,
        VC0=(M * c.V0 + m * c.v0) / (M + m),
        H0c=c.H0c,
        motion=sc.motion(),
        gravity=sc.maneuver.gravity,
        samples=SAMPLES,
    )
    rates = integrate(**kw, rtol=1e-12, formulation="rates")
    first = integrate(**kw, formulation="first-integral")
    H0c = np.broadcast_to(c.H0c, rates.Hc.shape)
    assert _rel(rates.Hc, H0c) < 1e-10
    assert _rel(first.Hc, H0c) < 1e-13
    assert _rel(rates.Omega, first.Omega) < 1e-9
    # the two generated functions agree at t = 0+ with the contact phase
    assert _rel(first.Omega[0], c.Omega0) < 1e-13


def test_cvodes_matches_too(case):
    d, ref, _ = case
    sc = Scenario.from_dict(d)
    sc = dataclasses.replace(
        sc, maneuver=dataclasses.replace(sc.maneuver, method="cvodes", rtol=1e-11)
    )
    res = simulate(sc)
    assert _rel(res.maneuver.Omega, ref["Omega"]) < TOL
    assert _rel(res.latch.impulse, ref["latch"]["impulse"], _impulse_scale(d)) < TOL


def test_force_law_callable_equals_builtin_forces():
    rng = np.random.default_rng(5)
    d = ind.random_scenario(rng, "minimum-jerk", "constant-rate", n_forces=2, samples=21)
    sc = Scenario.from_dict(d)
    forces = sc.maneuver.forces

    def law(t, state):
        out = []
        for f in forces:
            mag = -(f.k_attitude * state.rotation_vector @ f.axis + f.k_rate * state.Omega @ f.axis)
            out.append((f.lever_arm, mag * f.direction))
        return out

    sc_law = dataclasses.replace(sc, maneuver=dataclasses.replace(sc.maneuver, forces=law))
    a, b = simulate(sc), simulate(sc_law)
    assert _rel(b.maneuver.Omega, a.maneuver.Omega) < 1e-9
    assert _rel(b.maneuver.control_force, a.maneuver.control_force) < 1e-9
    assert _rel(b.maneuver.mechanism_torque, a.maneuver.mechanism_torque) < 1e-9
    assert _rel(b.latch.impulse, a.latch.impulse, _impulse_scale(d)) < 1e-9


def test_q_nu_form_equals_profiles():
    """Example 2 prescribed as the paper does, q(t) and ν(t) (Eq. 52a)."""
    d = builtin_dict("paper-example-2")
    a = -d["contact"]["main_point"][0]
    b = d["contact"]["rendezvous_point"][0]
    delta0 = d["rendezvous"]["attitude"]["angle"]
    mu0 = -d["contact"]["relative_angular_velocity"][2]
    sc = builtin("paper-example-2")

    def q(t):
        delta = delta0 - mu0 * t
        return ca.vertcat(-(a + b * ca.cos(delta)), -b * ca.sin(delta), 0)

    def nu(t):
        return ca.vertcat(0, 0, -mu0 + 0 * t)

    mv = dataclasses.replace(
        sc.maneuver, rotation="none", relative_position=q, relative_angular_velocity=nu
    )
    sc_qnu = dataclasses.replace(sc, maneuver=mv)
    x, y = simulate(sc), simulate(sc_qnu)
    assert _rel(y.maneuver.Omega, x.maneuver.Omega) < 1e-9
    assert np.abs(y.maneuver.C[-1] - np.eye(3)).max() < 1e-9
    assert _rel(y.latch.impulse, x.latch.impulse) < 1e-8
    assert _rel(y.latch.torque, x.latch.torque) < 1e-8
