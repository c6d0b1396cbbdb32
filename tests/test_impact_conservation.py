"""Conservation laws of the ``impact`` contact model over 1e5 random impacts, one batched call.

A point impulse is internal to the pair and acts at the contact point, so:

- linear momentum M V + m v is conserved (to 1e-13 relative);
- the angular momentum about the contact point, of the system and of each
  body on its own (the impulse has no moment about its point of action), is
  conserved (to 1e-13 relative);
- kinetic energy never increases (to 1e-12 relative of the energy before),
  and ``energy_loss`` is T⁻ - T⁺;
- the contact points do not interpenetrate on exit: u⁺·n ≥ 0 (to 1e-12 |u⁻|);
- P_n ≥ 0, the friction impulse is tangential and inside the Coulomb cone,
  and the friction and normal-work parts of the loss are each ≥ 0.

Nothing but the runtime's outputs and the inputs enter the checks.  The 1e5
batch runs on the compiled path (``needs_cc``: on the CasADi virtual machine
the general frictional path is integrated case by case in the graph and takes
minutes for 1e5); a 2000-case batch of the same draw runs everywhere.
"""

from __future__ import annotations

import numpy as np
import pytest

from docking import InputError, Vehicle, contact
from independent import impact as ii
from tests.conftest import needs_cc

MOMENTUM_TOL = 1e-13
ENERGY_TOL = 1e-12
SEED = 2127


def norm(x):
    return np.linalg.norm(x, axis=-1)


def mv(A, x):
    return np.einsum("...ij,...j->...i", A, x)


def dot(a, b):
    return np.einsum("...i,...i->...", a, b)


def run(n: int):
    d = ii.random_impacts(np.random.default_rng(SEED), n)
    main = Vehicle(d["M"], d["I"], d["U0"], d["Lambda0"], name="main")
    rdv = Vehicle(d["m"], d["i"], d["u0"], d["lambda0"], d["C"], name="rendezvous")
    r = contact(
        main,
        rdv,
        main_point=d["main_point"],
        rendezvous_point=d["rendezvous_point"],
        model="impact",
        normal=d["normal"],
        restitution=d["restitution"],
        friction=d["friction"],
    )
    return d, r


def check_conservation(d: dict, r) -> None:
    n_cases = d["M"].shape[0]
    M, m = d["M"][:, None], d["m"][:, None]
    C = d["C"]
    ip = C @ d["i"] @ np.swapaxes(C, 1, 2)  # m's inertia in main axes
    r_M = d["main_point"]
    r_m = mv(C, d["rendezvous_point"])
    U0, L0, u0, l0 = d["U0"], d["Lambda0"], d["u0"], d["lambda0"]
    V0, W0, v0, w0 = r.V0, r.Omega0, r.v0, r.omega0
    for a in (V0, W0, v0, w0, r.impulse):
        assert a.shape == (n_cases, 3) and np.all(np.isfinite(a))
    Pi = -r.impulse  # on m

    # linear momentum
    p_scale = norm(M * U0) + norm(m * u0) + norm(Pi)
    dp = norm(M * V0 + m * v0 - (M * U0 + m * u0)) / p_scale
    assert dp.max() <= MOMENTUM_TOL, f"linear momentum: {dp.max():.2e} in case {dp.argmax()}"
    # and each body's: the impulse on M is -Π, on m Π
    assert np.all(norm(M * (V0 - U0) - r.impulse) <= MOMENTUM_TOL * p_scale)

    # angular momentum about the contact point (mass centres at -r_M, -r_m from it)
    def about_contact(Ibody, w, mass, r, v):
        return mv(Ibody, w) - mass * np.cross(r, v)

    H_M = (about_contact(d["I"], W0, M, r_M, V0), about_contact(d["I"], L0, M, r_M, U0))
    H_m = (about_contact(ip, w0, m, r_m, v0), about_contact(ip, l0, m, r_m, u0))
    h_scale = (
        norm(mv(d["I"], L0))
        + norm(mv(ip, l0))
        + norm(M * np.cross(r_M, U0))
        + norm(m * np.cross(r_m, u0))
        + norm(np.cross(r_M, Pi))
        + norm(np.cross(r_m, Pi))
    )
    dh = norm((H_M[0] + H_m[0]) - (H_M[1] + H_m[1])) / h_scale
    assert dh.max() <= MOMENTUM_TOL, f"angular momentum: {dh.max():.2e} in case {dh.argmax()}"
    for H, body in ((H_M, "M"), (H_m, "m")):
        dh = norm(H[0] - H[1]) / h_scale
        assert dh.max() <= MOMENTUM_TOL, f"{body} about the contact point: {dh.max():.2e}"
    assert np.all(r.torque == 0)

    # kinetic energy never increases
    def kinetic(V, W, v, w):
        return 0.5 * (
            d["M"] * dot(V, V) + dot(W, mv(d["I"], W)) + d["m"] * dot(v, v) + dot(w, mv(ip, w))
        )

    T_before, T_after = kinetic(U0, L0, u0, l0), kinetic(V0, W0, v0, w0)
    gain = (T_after - T_before) / T_before
    assert gain.max() <= ENERGY_TOL, f"energy gained: {gain.max():.2e} in case {gain.argmax()}"
    assert np.all(r.energy_loss >= -ENERGY_TOL * T_before)
    assert np.all(np.abs(r.energy_loss - (T_before - T_after)) <= ENERGY_TOL * T_before)
    assert np.all(r.energy_loss_friction >= -ENERGY_TOL * T_before)
    # the normal impulse's share, (1 - e²)|W_c|, is not negative either
    assert np.all(r.energy_loss - r.energy_loss_friction >= -ENERGY_TOL * T_before)

    # no interpenetrating exit, and the result's own velocities say the same
    n = d["normal"] / norm(d["normal"])[:, None]
    u_minus = ii.batch_pre_contact_velocity(d)
    us = norm(u_minus)
    u_plus = (v0 + np.cross(w0, r_m)) - (V0 + np.cross(W0, r_M))
    assert np.all(norm(r.separation_velocity - u_plus) <= 1e-12 * (us + norm(u_plus)))
    un = dot(r.separation_velocity, n)
    assert un.min() >= -1e-12 * us[un.argmin()], f"exit u.n = {un.min():.3e}"
    clear = np.abs(un) > 1e-12 * us  # u⁺·n that is not roundoff of 0 (e = 0)
    assert np.array_equal(r.separating[clear], un[clear] > 0)

    # impulses: P_n >= 0, tangential friction within the cone
    assert np.all(r.normal_impulse >= 0)
    P = norm(Pi)
    assert np.all(np.abs(dot(r.friction_impulse, n)) <= 1e-12 * P)
    assert np.all(norm(r.impulse + r.normal_impulse[:, None] * n - r.friction_impulse) <= 1e-12 * P)
    assert np.all(
        norm(r.friction_impulse) <= d["friction"] * r.normal_impulse * (1 + 1e-9) + 1e-12 * P
    )
    assert len(r.modes) == n_cases


@needs_cc
def test_conservation_1e5_batched():
    d, r = run(100_000)
    check_conservation(d, r)


def test_conservation_batched():
    d, r = run(2_000)
    check_conservation(d, r)


@pytest.mark.parametrize("friction", [0.0, np.inf])
def test_conservation_closed_forms_1e5(friction):
    """The closed-form paths (frictionless, sticking) are fast on any machine: 1e5 cases.

    μ = ∞ removes the tangential velocity at once, leaving u_n1 = nᵀK⁻¹u⁻/nᵀK⁻¹n
    along n; the sticking impact exists where that still approaches (u_n1 < 0),
    and the other cases are refused naming ``friction`` (tested below)."""
    n_cases = 100_000
    d = ii.random_impacts(np.random.default_rng(SEED + 1), n_cases)
    d["friction"] = np.full(n_cases, friction)
    if friction == np.inf:
        keep = rough_approaching(d)
        d = {k: v[keep] for k, v in d.items()}
    main = Vehicle(d["M"], d["I"], d["U0"], d["Lambda0"], name="main")
    rdv = Vehicle(d["m"], d["i"], d["u0"], d["lambda0"], d["C"], name="rendezvous")
    r = contact(
        main,
        rdv,
        main_point=d["main_point"],
        rendezvous_point=d["rendezvous_point"],
        model="impact",
        normal=d["normal"],
        restitution=d["restitution"],
        friction=d["friction"],
    )
    # μ = ∞ has an unbounded cone: the cone check is vacuous, the rest holds
    check_conservation(d, r)


def batch_collision_matrix(d: dict) -> np.ndarray:
    """K = J 𝕄⁻¹ Jᵀ of every case (N, 3, 3): independent.impact.collision_matrix's
    12x12 mass matrix and contact Jacobian, stacked (a Python loop over 1e5
    cases took most of this module's time)."""
    n_cases = len(d["M"])
    E = np.broadcast_to(np.eye(3), (n_cases, 3, 3))
    C = d["C"]
    r_M, r_m = d["main_point"], mv(C, d["rendezvous_point"])

    def skew(w):
        z = np.zeros(len(w))
        return np.stack(
            [
                np.stack([z, -w[:, 2], w[:, 1]], -1),
                np.stack([w[:, 2], z, -w[:, 0]], -1),
                np.stack([-w[:, 1], w[:, 0], z], -1),
            ],
            -2,
        )

    mass = np.zeros((n_cases, 12, 12))
    mass[:, 0:3, 0:3] = d["M"][:, None, None] * E
    mass[:, 3:6, 3:6] = d["I"]
    mass[:, 6:9, 6:9] = d["m"][:, None, None] * E
    mass[:, 9:12, 9:12] = C @ d["i"] @ np.swapaxes(C, 1, 2)
    J = np.concatenate([-E, skew(r_M), E, -skew(r_m)], axis=2)
    K = J @ np.linalg.solve(mass, np.swapaxes(J, 1, 2))
    return 0.5 * (K + np.swapaxes(K, 1, 2))


def rough_approaching(d: dict) -> np.ndarray:
    """Whether u_n1 < 0 in each case (K from the independent 12x12 formulation)."""
    n = d["normal"] / norm(d["normal"])[:, None]
    u = ii.batch_pre_contact_velocity(d)
    K = batch_collision_matrix(d)
    for k in range(min(len(n), 20)):  # the stacked K is the independent function's
        c = ii.case(d, k)
        Kk = ii.collision_matrix(
            c["M"], c["I"], c["m"], c["i"], c["C"], c["main_point"], c["rendezvous_point"]
        )
        np.testing.assert_allclose(K[k], Kk, rtol=1e-13, atol=1e-13 * np.abs(Kk).max())
    w = np.linalg.solve(K, n[..., None])[..., 0]
    return dot(w, u) / dot(w, n) < 0


def test_rough_contact_that_separates_at_once_is_refused():
    d = ii.random_impacts(np.random.default_rng(SEED + 2), 400)
    bad = ~rough_approaching(d)
    assert bad.any()
    k = int(np.flatnonzero(bad)[0])
    c = ii.case(d, k)
    main = Vehicle(c["M"], c["I"], c["U0"], c["Lambda0"])
    rdv = Vehicle(c["m"], c["i"], c["u0"], c["lambda0"], c["C"])
    with pytest.raises(InputError) as exc:
        contact(
            main,
            rdv,
            main_point=c["main_point"],
            rendezvous_point=c["rendezvous_point"],
            model="impact",
            normal=c["normal"],
            restitution=c["restitution"],
            friction=np.inf,
        )
    assert exc.value.field == "friction" and "finite friction" in str(exc.value)
