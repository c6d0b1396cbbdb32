"""Control forces on m in the prescribed model (issue 23) against the independent formulation.

The paper's Eqs. (11)-(17) generalise to forces on m: the moment of m's forces
about the CMC enters Eq. (16), their sum the CMC's acceleration, and the
mechanism's wrench on M follows from Newton's law for each body.  The
independent two-body formulation (:class:`independent.TwoBodies`: M and m
free, held by the unknown constraint wrench, scipy DOP853) takes the forces
on m in m's own Newton-Euler equations, with the law of Eq. (44) read in
rendezvous axes (θ_m = rotvec(C0ᵀ A_m), ω), written without the product's
code.  Over seeded random 3-D scenarios with forces on both bodies and
gravity, the product's ``docking.simulate`` agrees with it to 1e-9.

One exact check needs no product code: with both profiles "none" m is held rigidly, so
a force on m equals the same force on M at the same point for M's motion,
and the mechanism passes it on to M (its wrench gains the force and moment).
"""

from __future__ import annotations

import os

import numpy as np
import pytest

import independent as ind
from independent import mechanism as im

SLOW = os.environ.get("DOCKING_SLOW_TESTS") == "1"
TOL = 1e-9
SAMPLES = 41


def _rel(got, want, floor: float = 0.0) -> float:
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    return float(np.max(np.abs(got - want)) / max(np.max(np.abs(want)), floor))


def _scenario(seed: int, translation: str, rotation: str, main: int, rendezvous: int) -> dict:
    """A random prescribed scenario (independent.random_scenario) with ``main`` forces
    on M and ``rendezvous`` on m, the integrator tight enough for 1e-9."""
    rng = np.random.default_rng(seed)
    d = ind.random_scenario(rng, translation, rotation, n_forces=main, samples=SAMPLES)
    m = float(d["rendezvous"]["mass"])
    d["maneuver"]["force"] += [im.random_force(rng, m, "rendezvous") for _ in range(rendezvous)]
    d["maneuver"]["rtol"] = 1e-12
    return d


#: (translation, rotation, forces on M, forces on m, seed)
CASES = [
    ("constant-velocity", "constant-rate", 1, 1, 2320),
    ("minimum-jerk", "minimum-jerk", 0, 2, 2321),
    ("minimum-jerk", "constant-rate", 2, 1, 2322),
] + (
    [
        ("constant-velocity", "minimum-jerk", 1, 2, 2323),
        ("none", "constant-rate", 1, 1, 2324),
        ("minimum-jerk", "none", 0, 1, 2325),
    ]
    if SLOW
    else []
)


@pytest.fixture(
    scope="module",
    params=CASES,
    ids=[f"{c[0]}-{c[1]}-{c[2]}M-{c[3]}m" for c in CASES],
)
def case(request):
    from docking import Scenario, simulate

    tr, rot, nM, nm, seed = request.param
    d = _scenario(seed, tr, rot, nM, nm)
    ref = ind.simulate(ind.from_scenario(d), samples=SAMPLES, rtol=1e-12, atol=1e-15)
    return d, ref, simulate(Scenario.from_dict(d))


def test_forces_on_m_maneuver_matches_two_free_bodies(case):
    d, ref, res = case
    mv = res.maneuver
    assert ref["C_drift"] < 1e-10  # the reference kept the prescribed relative attitude
    assert _rel(mv.Omega, ref["Omega"]) < TOL
    assert np.max(np.abs(mv.attitude - ref["attitude"])) < TOL
    assert _rel(mv.rotation_vector, ref["rotation_vector"], 1e-3) < TOL
    assert _rel(mv.VC, ref["VC"]) < TOL
    VC_T = ind.qmat(ref["attitude"][-1]).T @ ref["VC"][-1]
    assert _rel(mv.VC_T, VC_T) < TOL


def test_forces_on_m_loads(case):
    """Every control force in main axes at t, in the order given, with its point of
    application (m's: q + C L), and the mechanism wrench on M from Newton's law."""
    d, ref, res = case
    mv = res.maneuver
    assert mv.control_force.shape == ref["control_force"].shape
    assert _rel(mv.control_force, ref["control_force"]) < TOL
    assert _rel(mv.lever_arm, ref["lever_arm"]) < TOL
    assert _rel(mv.mechanism_force, ref["mechanism_force"]) < TOL
    assert _rel(mv.mechanism_torque, ref["mechanism_torque"]) < TOL
    # the forces on m did something: m's control forces are not negligible loads
    on_m = [k for k, f in enumerate(d["maneuver"]["force"]) if f.get("body") == "rendezvous"]
    assert np.max(np.abs(ref["control_force"][:, on_m])) > 1e-3


def test_forces_on_m_latch(case):
    d, ref, res = case
    scale = d["rendezvous"]["mass"] * 0.01  # m times 1 cm/s
    la = ref["latch"]
    assert _rel(res.latch.impulse, la["impulse"], scale) < TOL
    assert _rel(res.latch.torque, la["torque"], scale) < TOL
    assert _rel(res.latch.OmegaC_T, la["OmegaC_T"]) < TOL
    assert _rel(res.latch.U_T, la["U_T"]) < TOL


def test_forces_on_m_change_the_maneuver():
    """The same scenario with its forces on m removed is a different maneuver
    (the forces are not silently dropped), and body = "main" spelled out is the
    default."""
    from docking import Scenario, simulate

    d = _scenario(2329, "minimum-jerk", "minimum-jerk", 1, 1)
    with_m = simulate(Scenario.from_dict(d)).maneuver
    d_main = {**d, "maneuver": {**d["maneuver"], "force": d["maneuver"]["force"][:1]}}
    without = simulate(Scenario.from_dict(d_main)).maneuver
    assert _rel(with_m.Omega, without.Omega) > 1e-6
    explicit = {
        **d_main,
        "maneuver": {
            **d_main["maneuver"],
            "force": [{**d_main["maneuver"]["force"][0], "body": "main"}],
        },
    }
    same = simulate(Scenario.from_dict(explicit)).maneuver
    np.testing.assert_array_equal(same.Omega, without.Omega)
    np.testing.assert_array_equal(same.mechanism_torque, without.mechanism_torque)


# --------------------------------------------------------------------------
# An exact check of the extension that needs no product code: with both
# profiles "none" m is held rigidly to M, so a force on m and the same force on
# M at the same point (L, d, a turned by C0) move M alike (the virtual
# displacements of coincident points of the two bodies are equal), and the
# mechanism must pass the force on m through to M: its wrench on M gains the
# force and its moment.


def _moved_to_main(d: dict) -> dict:
    """``d`` with every force on m replaced by the equivalent force on M."""
    C0 = np.asarray(d["rendezvous"]["attitude"], float)
    q0 = np.asarray(d["contact"]["main_point"], float) - C0 @ d["contact"]["rendezvous_point"]
    forces = []
    for f in d["maneuver"]["force"]:
        if f.get("body") == "rendezvous":
            f = {
                **f,
                "body": "main",
                "lever_arm": (q0 + C0 @ f["lever_arm"]).tolist(),
                "direction": (C0 @ f["direction"]).tolist(),
                "axis": (C0 @ f["axis"]).tolist(),
            }
        forces.append(f)
    return {**d, "maneuver": {**d["maneuver"], "force": forces}}


def _rigid_case():
    d = _scenario(2330, "none", "none", 1, 2)
    return d, _moved_to_main(d)


def _check_equivalent(on_m: dict, on_M: dict, d: dict, tol: float) -> None:
    """``on_m``, ``on_M``: Omega, attitude, mechanism_force/torque, control_force,
    lever_arm and latch impulse of the two versions."""
    assert _rel(on_m["Omega"], on_M["Omega"]) < tol
    assert np.max(np.abs(on_m["attitude"] - on_M["attitude"])) < tol
    assert _rel(on_m["control_force"], on_M["control_force"]) < tol
    assert _rel(on_m["lever_arm"], on_M["lever_arm"]) < tol
    k = [j for j, f in enumerate(d["maneuver"]["force"]) if f.get("body") == "rendezvous"]
    f_m = on_M["control_force"][:, k].sum(axis=1)
    n_m = np.cross(on_M["lever_arm"][:, k], on_M["control_force"][:, k]).sum(axis=1)
    assert np.max(np.abs(f_m)) > 1e-2  # the forces on m are real loads
    assert _rel(on_m["mechanism_force"], on_M["mechanism_force"] + f_m) < tol
    assert _rel(on_m["mechanism_torque"], on_M["mechanism_torque"] + n_m) < tol
    scale = d["rendezvous"]["mass"] * 0.01
    assert _rel(on_m["impulse"], on_M["impulse"], scale) < tol


def _independent(d: dict) -> dict:
    r = ind.simulate(ind.from_scenario(d), samples=SAMPLES, rtol=1e-12, atol=1e-15)
    return {**r, "impulse": r["latch"]["impulse"]}


def test_independent_force_on_rigidly_held_m_equals_force_on_M():
    d, d_main = _rigid_case()
    _check_equivalent(_independent(d), _independent(d_main), d, 1e-9)


def test_product_force_on_rigidly_held_m_equals_force_on_M():
    from docking import Scenario, simulate

    d, d_main = _rigid_case()

    def run(x):
        r = simulate(Scenario.from_dict(x))
        mv = r.maneuver
        keys = ("Omega", "attitude", "control_force", "lever_arm")
        out = {k: getattr(mv, k) for k in keys}
        out.update(
            mechanism_force=mv.mechanism_force,
            mechanism_torque=mv.mechanism_torque,
            impulse=r.latch.impulse,
        )
        return out

    _check_equivalent(run(d), run(d_main), d, 1e-9)
