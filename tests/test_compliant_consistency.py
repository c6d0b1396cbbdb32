"""The compliant contact against the impulsive models it must reduce to.

(a) A single frictionless sphere-plane impact between the two free vehicles has
    the derived e(zeta) as its apparent restitution (the relative normal
    velocity of the contact points out over in), zeta = c / (2 sqrt(k m_eff)),
    m_eff = 1 / n^T K n the effective mass of the collision matrix at the
    contact point at onset.  It is exact when the contact is one-dimensional
    (the normal through both mass centres, no rates); off the mass centres the
    bodies turn during the contact and the apparent restitution differs by
    O(v tau / L) (tau the contact time, L the lever arm), so the stiffness is
    chosen to make that < 1e-6.
(b) As k grows the outcome (momenta of each body after the episode) converges
    to ``docking.contact(model="impact")`` (issue 21's Stronge impact, which
    is Newton's without friction) with that e, at the onset's state: the error
    falls like tau ~ k^-1/2 over three stiffnesses.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from independent import compliant as ic
from tests.test_compliant_independent import have_capture, run_product

pytestmark = pytest.mark.skipif(not have_capture(), reason="docking.capture is not in this build")

M_, m_ = 2.0e4, 7.0e3
I_ = np.array([[1.0e5, 2.0e3, 0.0], [2.0e3, 2.0e5, 1.0e3], [0.0, 1.0e3, 2.5e5]])
i_ = np.array([[2.0e4, -5.0e2, 0.0], [-5.0e2, 3.0e4, 0.0], [0.0, 0.0, 4.0e4]])
RADIUS = 0.1


def _case(*, central: bool, closing: float, stiffness: float, rates: bool, **law) -> dict:
    """m's probe towards a plane of M, 2 cm away; ``central``: on the line of both
    mass centres along the normal (a one-dimensional contact)."""
    C0 = ic._rotation(np.random.default_rng(3)) if not central else np.eye(3)
    if central:
        a = np.array([1.0, 0.0, 0.0])
        point, arm = np.array([5.0, 0.0, 0.0]), np.array([-2.0, 0.0, 0.0])
    else:
        a = np.array([1.0, 0.2, -0.1]) / math.sqrt(1.05)
        point, arm = np.array([5.0, 1.5, 0.3]), np.array([-2.0, 0.7, -0.4])
    rho = C0.T @ arm
    position = point + (RADIUS + 0.02) * a - C0 @ rho
    lateral = np.cross(a, [0.0, 0.0, 1.0]) if not central else np.zeros(3)
    case = {
        "main": {
            "mass": M_,
            "inertia": I_.tolist(),
            "velocity": [0.002, 0.0, 0.001] if not central else [0.0, 0.0, 0.0],
            "angular_velocity": [0.003, -0.002, 0.004] if rates else [0.0, 0.0, 0.0],
        },
        "rendezvous": {
            "mass": m_,
            "inertia": i_.tolist(),
            "attitude": C0.tolist(),
            "velocity": (-closing * a + 0.2 * closing * lateral).tolist(),
            "angular_velocity": [-0.004, 0.002, 0.003] if rates else [0.0, 0.0, 0.0],
        },
        "position": position.tolist(),
        "probes": [{"center": rho.tolist(), "radius": RADIUS}],
        "guides": [{"shape": "plane", "point": point.tolist(), "axis": a.tolist()}],
        "capture": {"point": [0.0, 50.0, 0.0], "radius": 0.01, "max_speed": 0.01},
        "stiffness": stiffness,
        "friction": 0.0,
        "friction_velocity": 1e-3,
        "duration": 0.05 / closing + 2.0,
    }
    case.update(law)
    return case


def _state_at(case: dict, t: float) -> dict:
    res = run_product(dict(case, duration=float(t)), samples=3)
    return {k: np.asarray(v, float) for k, v in res.final.items()}


def _contact(case: dict, s: dict):
    """(n, X, relative velocity of m's material point at X to M's) [inertial]."""
    C_M, C_m = s["main_attitude"], s["rendezvous_attitude"]
    p = s["rendezvous_position"] + C_m @ np.asarray(case["probes"][0]["center"])
    n = C_M @ np.asarray(case["guides"][0]["axis"])
    X = p - RADIUS * n
    u = s["rendezvous_velocity"] + np.cross(
        C_m @ s["rendezvous_angular_velocity"], X - s["rendezvous_position"]
    )
    u = u - s["main_velocity"] - np.cross(C_M @ s["main_angular_velocity"], X - s["main_position"])
    return n, X, u


def _effective_mass(s: dict, n: np.ndarray, X: np.ndarray) -> float:
    """1 / n^T K n at X: K = (1/M + 1/m) E - [r_M]x I'^-1 [r_M]x - [r_m]x i'^-1 [r_m]x."""
    C_M, C_m = s["main_attitude"], s["rendezvous_attitude"]
    aM, am = np.cross(X - s["main_position"], n), np.cross(X - s["rendezvous_position"], n)
    IiI, iiI = C_M @ np.linalg.inv(I_) @ C_M.T, C_m @ np.linalg.inv(i_) @ C_m.T
    return 1.0 / (1 / M_ + 1 / m_ + aM @ IiI @ aM + am @ iiI @ am)


def _one_episode(case: dict):
    res = run_product(case)
    assert res.bumps == 1 and not res.captured
    (ep,) = res.episodes
    assert np.isfinite(ep.end)
    return res, ep


def test_the_derived_restitution_is_the_independent_closed_form():
    from docking.phases.compliant_restitution import (
        damping_ratio_from_restitution,
        restitution_from_damping_ratio,
    )

    for z in (0.0, 0.1, 0.5, 1 / math.sqrt(2), 0.95, 1.0, 1.3, 5.0):
        assert float(restitution_from_damping_ratio(z)) == pytest.approx(
            ic.restitution(z), rel=1e-12, abs=1e-15
        )
    for e in (0.1, 0.5, 0.9, 1.0):
        assert float(damping_ratio_from_restitution(e)) == pytest.approx(
            ic.damping_ratio(e), rel=1e-10, abs=1e-14
        )


@pytest.mark.parametrize(
    "central,stiffness,closing,zeta",
    [
        (True, 2.0e5, 0.1, 0.3),
        (True, 2.0e5, 0.1, 1.6),
        (False, 1.0e12, 0.02, 0.3),
        (False, 1.0e12, 0.02, 0.9),
    ],
)
def test_apparent_restitution_is_the_derived_one(central, stiffness, closing, zeta):
    from docking.phases.compliant_restitution import restitution_from_damping_ratio

    probe = _case(central=central, closing=closing, stiffness=stiffness, rates=False, damping=1.0)
    # the onset (damping does not matter before it), then c for the wanted zeta there
    _, ep = _one_episode(probe)
    s0 = _state_at(probe, ep.start)
    n, X, u_in = _contact(probe, s0)
    m_eff = _effective_mass(s0, n, X)
    if central:
        assert m_eff == pytest.approx(M_ * m_ / (M_ + m_), rel=1e-12)
    c = 2 * zeta * math.sqrt(stiffness * m_eff)
    case = dict(probe, damping=c)
    _, ep = _one_episode(case)
    s0, s1 = _state_at(case, ep.start), _state_at(case, ep.end)
    n0, _, u0 = _contact(case, s0)
    n1, _, u1 = _contact(case, s1)
    assert u0 @ n0 < 0 < u1 @ n1
    e = -(u1 @ n1) / (u0 @ n0)
    assert e == pytest.approx(float(restitution_from_damping_ratio(zeta)), abs=1e-6)


def _momenta_after(case: dict, res) -> np.ndarray:
    """V, v, C_M I Omega, C_m i omega (inertial; each constant in free flight)."""
    f = {k: np.asarray(v, float) for k, v in res.final.items()}
    return np.concatenate(
        [
            f["main_velocity"],
            f["rendezvous_velocity"],
            f["main_attitude"] @ I_ @ f["main_angular_velocity"],
            f["rendezvous_attitude"] @ i_ @ f["rendezvous_angular_velocity"],
        ]
    )


def _impulsive(case: dict, s: dict, e: float) -> np.ndarray:
    """docking.contact(model="impact") at the onset's state, in main axes at onset."""
    from docking import Vehicle, contact

    C_M, C_m = s["main_attitude"], s["rendezvous_attitude"]
    n, X, _ = _contact(case, s)
    C = C_M.T @ C_m
    main = Vehicle(M_, I_, C_M.T @ s["main_velocity"], s["main_angular_velocity"], name="main")
    rdv = Vehicle(
        m_,
        i_,
        C_M.T @ s["rendezvous_velocity"],
        C @ s["rendezvous_angular_velocity"],
        C,
        name="rendezvous",
    )
    res = contact(
        main,
        rdv,
        main_point=C_M.T @ (X - s["main_position"]),
        rendezvous_point=C_m.T @ (X - s["rendezvous_position"]),
        model="impact",
        normal=C_M.T @ n,
        restitution=e,
        friction=0.0,
    )
    return np.concatenate(
        [
            C_M @ np.asarray(res.V0),
            C_M @ np.asarray(res.v0),
            C_M @ I_ @ np.asarray(res.Omega0),
            C_M @ C @ i_ @ C.T @ np.asarray(res.omega0),
        ]
    )


def test_the_outcome_converges_to_the_impulsive_impact_as_k_grows():
    e = 0.5
    errors = []
    for k in (1e6, 1e7, 1e8):
        case = _case(central=False, closing=0.08, stiffness=k, rates=True, restitution=e)
        res, ep = _one_episode(case)
        got = _momenta_after(case, res)
        want = _impulsive(case, _state_at(case, ep.start), e)
        err = max(
            np.linalg.norm(got[b : b + 3] - want[b : b + 3]) / np.linalg.norm(want[b : b + 3])
            for b in range(0, 12, 3)
        )
        errors.append(err)
    assert errors[0] > errors[1] > errors[2]
    assert errors[-1] < 1e-3
    # tau ~ k^-1/2: a decade of k takes the error down by ~sqrt(10)
    rates = -np.diff(np.log10(errors))
    assert np.all((rates > 0.4) & (rates < 0.6)), (errors, rates)
