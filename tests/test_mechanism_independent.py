"""The impedance mechanism (issue 23) against an independent formulation.

:mod:`independent.mechanism` integrates M and m as two free rigid bodies in the
inertial frame (26 states, scipy DOP853 at rtol 1e-12) under the wrench law of
the mechanism (a spring-damper in port axes tracking the prescribed profile),
with control forces on both bodies and uniform gravity, then latches with
:func:`independent.solve_latch` at the actual state at T.  It is written
without the product's code.

- Its own invariants first, so that it is a trustworthy reference: without
  control forces or gravity the linear momentum and the angular momentum about
  the CMC are conserved to 1e-10; without damping, with a constant reference
  and an isotropic K_r, the kinetic plus spring energy is conserved as well
  (and, as the wrench law says, not with an anisotropic K_r).
- Then the product's ``docking.simulate`` of the same seeded random 3-D
  scenarios agrees with it to 1e-8: Ω history, attitude, final states,
  tracking error, control forces, mechanism force and torque on M, latch
  impulse and torque.

``DOCKING_SLOW_TESTS=1`` runs more random cases.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

import independent as ind
from independent import mechanism as im

SLOW = os.environ.get("DOCKING_SLOW_TESTS") == "1"
TOL = 1e-8
SAMPLES = 21


def _rel(got, want, floor: float = 0.0) -> float:
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    return float(np.max(np.abs(got - want)) / max(np.max(np.abs(want)), floor))


# --------------------------------------------------------------------------
# The independent model's own invariants (no product code involved)


def _perturbed(d: dict, rng: np.random.Generator) -> tuple[dict, np.ndarray]:
    """The parameters of ``d`` and its state after contact with m's velocity and
    rate perturbed, so that the springs swing well away from the reference."""
    s = im.from_scenario(d)
    motion = im.motion_of(s)
    y0 = im.initial_state(s, im.contact_of(s, motion))
    y0[9:12] += rng.uniform(-0.05, 0.05, 3)
    y0[23:26] += rng.uniform(-0.03, 0.03, 3)
    return s, y0


@pytest.mark.parametrize("seed", [231, 232] + ([233, 234, 235] if SLOW else []))
def test_independent_model_conserves_momentum(seed):
    """Collinear equal and opposite forces at m's port point and opposite couples:
    P and h about the CMC stay constant, with damping and a moving reference."""
    rng = np.random.default_rng(seed)
    d = im.random_case(
        rng, "minimum-jerk", "constant-rate", main_forces=0, rendezvous_forces=0, gravity=False
    )
    s, y0 = _perturbed(d, rng)
    r = im.simulate(s, y0=y0, samples=SAMPLES)
    P, H = r["P"], r["Hc"]
    assert _rel(P, P[:1]) < 1e-10
    assert _rel(H, H[:1]) < 1e-10
    # not trivially: the mechanism carried real loads and m was off its reference
    assert np.max(np.abs(r["tracking_position"])) > 1e-3
    assert np.max(np.abs(r["tracking_angle"])) > 1e-3


def _energy_case(seed: int, isotropic: bool):
    rng = np.random.default_rng(seed)
    d = im.random_case(
        rng, "none", "none", main_forces=0, rendezvous_forces=0, gravity=False, duration=(8, 8)
    )
    k = np.array(d["maneuver"]["mechanism"]["stiffness"])
    if isotropic:
        k[3:] = k[3:].mean()
    d["maneuver"]["mechanism"] = {"stiffness": k.tolist(), "damping": [0.0] * 6}
    s, y0 = _perturbed(d, rng)
    r = im.simulate(s, y0=y0, samples=41)
    model = r["model"]
    # the CMC's kinetic energy is constant on its own (no external force): leave it
    # out, so the check is relative to the energy of the relative motion
    cmc = 0.5 * (s["M"] + s["m"]) * np.sum(r["VC"] ** 2, axis=1)
    E = np.array([model.energy(t, y) for t, y in zip(r["t"], r["y"], strict=True)]) - cmc
    spring = E - (
        np.array(
            [
                0.5
                * (
                    s["M"] * y[3:6] @ y[3:6]
                    + s["m"] * y[9:12] @ y[9:12]
                    + y[16:19] @ s["I"] @ y[16:19]
                    + y[23:26] @ s["i"] @ y[23:26]
                )
                for y in r["y"]
            ]
        )
        - cmc
    )
    return E, spring, r


def test_independent_model_conserves_energy_without_damping():
    """Zero damping, constant reference, anisotropic K_t in a rotated port frame,
    isotropic K_r: kinetic plus spring energy is constant."""
    E, spring, r = _energy_case(2301, isotropic=True)
    assert np.max(np.abs(E - E[0])) < 1e-10 * E[0]
    assert np.max(spring) - np.min(spring) > 0.1 * E[0]  # energy did move between the two
    P, H = r["P"], r["Hc"]
    assert _rel(P, P[:1]) < 1e-10 and _rel(H, H[:1]) < 1e-10


def test_anisotropic_rotational_stiffness_is_not_conservative():
    """The couple K_r θ is the gradient of ½θᵀK_rθ only for an isotropic K_r: the
    same check fails by orders of magnitude otherwise (so it can fail)."""
    E, _, _ = _energy_case(2301, isotropic=False)
    assert np.max(np.abs(E - E[0])) > 1e-6 * E[0]


def test_independent_rotation_helpers_match_scipy():
    """The model's own rotation vector (Shepperd) and Rodrigues' formula."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(7)
    for k in range(200):
        v = rng.normal(size=3)
        v *= (np.pi * (1 - 1e-9) if k % 4 == 0 else rng.uniform(0, np.pi)) / np.linalg.norm(v)
        C = Rotation.from_rotvec(v).as_matrix()
        assert np.max(np.abs(im.rotation_vector(C) - v)) < 1e-9
        assert np.max(np.abs(im.rotation_matrix(v) - C)) < 1e-14
    assert np.max(np.abs(im.rotation_vector(np.eye(3)))) == 0.0


# --------------------------------------------------------------------------
# The product against it


#: (translation, rotation, forces on M, forces on m, seed)
CASES = [
    ("minimum-jerk", "minimum-jerk", 1, 1, 2310),
    ("constant-velocity", "constant-rate", 1, 2, 2311),
    ("minimum-jerk", "constant-rate", 2, 0, 2312),
] + (
    [
        ("constant-velocity", "minimum-jerk", 1, 1, 2313),
        ("none", "constant-rate", 0, 2, 2314),
        ("minimum-jerk", "none", 2, 1, 2315),
    ]
    if SLOW
    else []
)


def _case_params():
    return [
        pytest.param((tr, rot, nM, nm, seed), id=f"{tr}-{rot}-{nM}M-{nm}m")
        for tr, rot, nM, nm, seed in CASES
    ]


@pytest.fixture(scope="module", params=_case_params())
def case(request):
    from docking import Scenario, simulate

    tr, rot, nM, nm, seed = request.param
    rng = np.random.default_rng(seed)
    d = im.random_case(rng, tr, rot, main_forces=nM, rendezvous_forces=nm, samples=SAMPLES)
    d["maneuver"]["rtol"] = 1e-12
    ref = im.simulate(im.from_scenario(d), samples=SAMPLES, rtol=1e-12, atol=1e-15)
    return d, ref, simulate(Scenario.from_dict(d))


def _aligned(q_got, q_ref):
    """Quaternions up to sign (q and -q are the same attitude)."""
    q_got = np.asarray(q_got, float)
    sign = np.sign(np.sum(q_got * q_ref, axis=1, keepdims=True))
    return q_got * sign


def test_impedance_maneuver_matches_two_free_bodies(case):
    d, ref, res = case
    mv = res.maneuver
    assert getattr(mv, "mechanism", "impedance") == "impedance"
    assert _rel(res.contact.Omega0, ref["contact"]["Omega0"]) < TOL
    assert _rel(mv.t, ref["t"]) < 1e-14
    assert _rel(mv.Omega, ref["Omega"]) < TOL
    assert np.max(np.abs(_aligned(mv.attitude, ref["attitude"]) - ref["attitude"])) < TOL
    assert _rel(mv.rotation_vector, ref["rotation_vector"], 1e-3) < TOL
    assert _rel(mv.VC, ref["VC"]) < TOL
    assert _rel(mv.Hc, ref["Hc"]) < TOL


def test_impedance_actual_relative_state_and_tracking(case):
    """q, q̇', C, ν, s and m's rate are the actual state (no longer the reference)."""
    d, ref, res = case
    mv = res.maneuver
    scale = float(np.max(np.abs(ref["q"])))
    for key, floor in (
        ("q", scale),
        ("port_position", scale),
        ("qdot_rel", 1e-3),
        ("C", 1.0),
        ("nu", 1e-3),
        ("omega", 1e-3),
    ):
        assert _rel(getattr(mv, key), ref[key], floor) < TOL, key
    # the tracking error, port axes: position against the port's size, angle against 1 mrad
    assert _rel(mv.tracking_position, ref["tracking_position"], 1e-3 * scale) < TOL
    assert _rel(mv.tracking_angle, ref["tracking_angle"], 1e-3) < TOL
    assert np.max(np.abs(ref["tracking_position"])) > 1e-6  # the mechanism did yield


def test_impedance_final_state(case):
    _, ref, res = case
    mv = res.maneuver
    assert _rel(mv.Omega_T, ref["Omega_T"]) < TOL
    assert _rel(mv.VC_T, ref["VC_T"]) < TOL
    assert _rel(res.latch.V_T, ref["V_T"]) < TOL
    assert _rel(res.latch.V_T + res.latch.qdot_T, ref["v_T"]) < TOL


def test_impedance_loads_match_the_wrench_law(case):
    """The mechanism force and torque on M (−F at m's port point, −N), the control
    forces and their points of application, all in main axes at t."""
    _, ref, res = case
    mv = res.maneuver
    assert _rel(mv.mechanism_force, ref["mechanism_force"]) < TOL
    assert _rel(mv.mechanism_torque, ref["mechanism_torque"]) < TOL
    if ref["control_force"].shape[1]:
        assert _rel(mv.control_force, ref["control_force"]) < TOL
        assert _rel(mv.lever_arm, ref["lever_arm"]) < TOL


def test_impedance_latch_at_the_actual_state(case):
    d, ref, res = case
    scale = d["rendezvous"]["mass"] * 0.01  # m times 1 cm/s
    la = ref["latch"]
    assert _rel(res.latch.impulse, la["impulse"], scale) < TOL
    assert _rel(res.latch.torque, la["torque"], scale) < TOL
    assert _rel(res.latch.OmegaC_T, la["OmegaC_T"]) < TOL
    assert _rel(res.latch.U_T, la["U_T"]) < TOL


@pytest.mark.skipif(not SLOW, reason="DOCKING_SLOW_TESTS=1: three stiff runs of the reference")
def test_independent_formulations_agree_in_the_stiff_limit():
    """The two independent formulations against each other, with a force on each
    body and gravity: as the stiffness grows at a fixed damping ratio the
    impedance reference converges to the prescribed one (Ω history falls
    about as 1/ω_n²), which checks the prescribed model's forces on m too."""
    rng = np.random.default_rng(5)
    d = im.random_case(rng, "minimum-jerk", "minimum-jerk", duration=(3, 3), samples=41)
    p = ind.simulate(ind.from_scenario(d), samples=41)
    errors = []
    for wn in (3.0, 6.0, 12.0):
        mech = im.random_mechanism(np.random.default_rng(1), d, omega_n=(wn, wn), zeta=(0.7, 0.7))
        d["maneuver"]["mechanism"] = mech["mechanism"]
        r = im.simulate(im.from_scenario(d), samples=41)
        errors.append(_rel(r["Omega"], p["Omega"]))
    assert errors[0] > 2.5 * errors[1] > 6 * errors[2]
    assert errors[2] < 0.1
