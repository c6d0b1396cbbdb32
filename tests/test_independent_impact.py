"""The independent impact (independent/impact.py) checked on its own.

It is the reference of the ``impact`` contact model's tests, so it is held
here to the physics without the runtime: the collision matrix against the
textbook formula, momentum conservation of its own integration, the energy
balance of Stronge's law, the solid sphere on a wall, the frictionless and
sticking closed forms, and convergence in the regularisation δ.
"""

from __future__ import annotations

import numpy as np
import pytest

from independent import impact as ii

GEOMETRY = ("M", "I", "m", "i", "C", "main_point", "rendezvous_point")
ARGS11 = ii.ARGUMENTS[:11]  # the common inputs: the bodies and the contact points


def skew(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def unit(x):
    x = np.asarray(x, float)
    return x / np.linalg.norm(x)


@pytest.fixture(scope="module")
def cases():
    d = ii.random_impacts(np.random.default_rng(2101), 60)
    out = []
    for k in range(60):
        c = ii.case(d, k)
        out.append((c, ii.impact_case(c)))
    return out


def sticking(c, K, u_minus):
    """The sticking closed form (μ = ∞) of the contract, for comparison only."""
    n, e = unit(c["normal"]), c["restitution"]
    Ki = np.linalg.inv(K)
    un1 = n @ Ki @ u_minus / (n @ Ki @ n)
    return Ki @ (-e * un1 * n - u_minus)  # impulse on m


# ---------------------------------------------------------------- the random cases
def test_random_impacts_are_valid_and_approach():
    rng = np.random.default_rng(7)
    d = ii.random_impacts(rng, 2000)
    u = ii.batch_pre_contact_velocity(d)
    assert np.all(np.einsum("ni,ni->n", u, d["normal"]) < 0)
    assert np.allclose(np.linalg.norm(d["normal"], axis=1), 1.0)
    assert np.all((d["M"] >= 10) & (d["M"] <= 1e4) & (d["m"] >= 10) & (d["m"] <= 1e4))
    C = d["C"]
    assert np.allclose(C @ np.swapaxes(C, 1, 2), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(C), 1.0)
    for inertia in (d["I"], d["i"]):
        assert np.allclose(inertia, np.swapaxes(inertia, 1, 2))
        w = np.linalg.eigvalsh(inertia)
        assert np.all(w > 0)
        assert np.all(w[:, 0] + w[:, 1] >= w[:, 2] * (1 - 1e-12))  # triangle inequality
    for key in ("restitution", "friction"):
        x = d[key]
        assert np.all((x >= 0) & (x <= 1))
        assert np.any(x == 0) and np.any(x == 1)
    # the batch and the one-case pre-contact velocities are the same formula
    k = 17
    one = ii.pre_contact_velocity(*(ii.case(d, k)[a] for a in ARGS11))
    assert np.allclose(one, u[k], rtol=0, atol=1e-14 * np.linalg.norm(u[k]))
    # seeded
    again = ii.random_impacts(np.random.default_rng(7), 2000)
    assert all(np.array_equal(d[a], again[a]) for a in d)


def test_collision_matrix_is_the_textbook_formula():
    """J 𝕄⁻¹ Jᵀ (12x12, first principles) equals (1/M + 1/m) E - [r_m]x i'⁻¹ [r_m]x -
    [r_M]x I⁻¹ [r_M]x, the contract's K; symmetric positive definite."""
    d = ii.random_impacts(np.random.default_rng(11), 200)
    for k in range(200):
        c = ii.case(d, k)
        K = ii.collision_matrix(*(c[a] for a in GEOMETRY))
        r_M, r_m = c["main_point"], c["C"] @ c["rendezvous_point"]
        ip = c["C"] @ c["i"] @ c["C"].T
        ref = (
            (1 / c["M"] + 1 / c["m"]) * np.eye(3)
            - skew(r_m) @ np.linalg.inv(ip) @ skew(r_m)
            - skew(r_M) @ np.linalg.inv(c["I"]) @ skew(r_M)
        )
        assert np.abs(K - ref).max() <= 1e-12 * np.abs(ref).max()
        assert np.array_equal(K, K.T)
        assert np.linalg.eigvalsh(K).min() >= (1 / c["M"] + 1 / c["m"]) * (1 - 1e-12)


# ---------------------------------------------------------------- own integration
def test_momentum_conserved_by_own_integration(cases):
    """Linear momentum, and each body's angular momentum about the contact point
    (a point impulse there has no moment about it), to 1e-13."""
    for c, r in cases:
        M, m = c["M"], c["m"]
        r_M, r_m = c["main_point"], c["C"] @ c["rendezvous_point"]
        ip = c["C"] @ c["i"] @ c["C"].T
        p0 = M * c["U0"] + m * c["u0"]
        scale = np.linalg.norm(M * c["U0"]) + np.linalg.norm(m * c["u0"])
        scale += np.linalg.norm(r["impulse"])
        assert np.abs(M * r["V0"] + m * r["v0"] - p0).max() <= 1e-13 * scale
        # about the contact point: centres at -r_M, -r_m from it
        h_M = (c["I"] @ r["Omega0"] - M * np.cross(r_M, r["V0"])) - (
            c["I"] @ c["Lambda0"] - M * np.cross(r_M, c["U0"])
        )
        h_m = (ip @ r["omega0"] - m * np.cross(r_m, r["v0"])) - (
            ip @ c["lambda0"] - m * np.cross(r_m, c["u0"])
        )
        h_scale = (
            np.linalg.norm(c["I"] @ c["Lambda0"])
            + np.linalg.norm(ip @ c["lambda0"])
            + np.linalg.norm(M * np.cross(r_M, c["U0"]))
            + np.linalg.norm(m * np.cross(r_m, c["u0"]))
            + np.linalg.norm(np.cross(r_M, r["impulse"]))
            + np.linalg.norm(np.cross(r_m, r["impulse"]))
        )
        assert np.abs(h_M).max() <= 1e-13 * h_scale
        assert np.abs(h_m).max() <= 1e-13 * h_scale
        # H about the combined mass centre after impact equals the one before
        q = r_M - r_m
        mu_r = M * m / (M + m)
        H_before = c["I"] @ c["Lambda0"] + ip @ c["lambda0"] + mu_r * np.cross(q, c["u0"] - c["U0"])
        assert np.abs(r["H0c"] - H_before).max() <= 1e-13 * h_scale


def test_energy_balance_of_own_integration(cases):
    """T⁻ - T⁺ = (1 - e²)|W_c| + μ ∫|u_t| dP_n ≥ 0; u⁺·n ≥ 0; u = u⁻ + K Π."""
    for c, r in cases:
        n, e = unit(c["normal"]), c["restitution"]
        K, um = r["K"], r["u_minus"]
        scale = 0.5 * um @ np.linalg.solve(K, um)  # kinetic energy of the relative motion
        T = kinetic(c, c["U0"], c["Lambda0"], c["u0"], c["lambda0"])
        T_after = kinetic(c, r["V0"], r["Omega0"], r["v0"], r["omega0"])
        assert abs((T - T_after) - r["energy_loss"]) <= 1e-12 * T
        assert r["energy_loss"] >= -1e-13 * scale
        assert r["energy_loss_friction"] >= 0
        assert r["compression_work"] < 0
        assert r["energy_loss_normal"] == pytest.approx(-(1 - e * e) * r["compression_work"])
        # the works integrated along the impact against the impulse's
        assert abs(r["energy_loss_work"] - r["energy_loss"]) <= 1e-10 * scale
        assert abs(r["energy_loss_normal"] + r["energy_loss_friction"] - r["energy_loss"]) <= (
            1e-8 * scale  # μ ∫ u_t·u_t/√(u_t² + δ²) against μ ∫ |u_t|: O(δ)
        )
        Pi = -r["impulse"]
        assert np.abs(r["separation_velocity"] - (um + K @ Pi)).max() <= 1e-12 * np.linalg.norm(um)
        assert np.abs(r["integrated_velocity"] - r["separation_velocity"]).max() <= (
            1e-10 * np.linalg.norm(um)
        )
        u_n = r["separation_velocity"] @ n
        assert u_n >= -1e-12 * np.linalg.norm(um)
        assert r["separating"] == (u_n > 0)
        assert r["normal_impulse"] > 0
        # the friction impulse is tangential and within the cone
        f = r["friction_impulse"]
        assert abs(f @ n) <= 1e-12 * np.linalg.norm(Pi)
        assert np.linalg.norm(f) <= c["friction"] * r["normal_impulse"] * (1 + 1e-9) + (
            1e-13 * np.linalg.norm(Pi)
        )
        assert np.allclose(
            r["impulse"], -(r["normal_impulse"] * n) + f, rtol=0, atol=1e-12 * np.linalg.norm(Pi)
        )


def kinetic(c, V, W, v, w):
    ip = c["C"] @ c["i"] @ c["C"].T
    return 0.5 * (c["M"] * V @ V + W @ c["I"] @ W + c["m"] * v @ v + w @ ip @ w)


def test_all_modes_occur_and_are_named(cases):
    seen = {mode for _, r in cases for mode in r["modes"]}
    assert seen <= set(ii.MODES)
    big = ii.random_impacts(np.random.default_rng(2), 300)
    seen = {ii.impact_case(ii.case(big, k))["modes"] for k in range(300)}
    assert {("slip",), ("slip", "stick"), ("slip", "reversal")} <= seen


def test_regularisation_converges(cases):
    """δ = 1e-9 |u⁻| against δ = 1e-11 |u⁻|: the regularisation error is O(δ)."""
    for c, r in cases[:30]:
        if abs(r["cone_ratio"] - 1) < 1e-3:
            continue
        us = np.linalg.norm(r["u_minus"])
        fine = ii.impact_case(c, delta=1e-11 * us * max(1.0, c["friction"]))
        P = np.linalg.norm(r["impulse"])
        assert np.abs(fine["impulse"] - r["impulse"]).max() <= 1e-7 * P
        assert fine["modes"] == r["modes"]


# ---------------------------------------------------------------- analytic
def test_frictionless_closed_form():
    d = ii.random_impacts(np.random.default_rng(5), 30)
    for k in range(30):
        c = ii.case(d, k)
        c["friction"] = 0.0
        r = ii.impact_case(c)
        n, e, K, um = unit(c["normal"]), c["restitution"], r["K"], r["u_minus"]
        un, kn = um @ n, n @ K @ n
        assert abs(r["normal_impulse"] - (-(1 + e) * un / kn)) <= 1e-12 * abs(un / kn)
        loss = 0.5 * (1 - e * e) * un * un / kn
        assert abs(r["energy_loss"] - loss) <= 1e-12 * 0.5 * un * un / kn
        assert abs(r["separation_velocity"] @ n + e * un) <= 1e-12 * abs(un)
        assert r["energy_loss_friction"] == 0
        assert np.abs(r["friction_impulse"]).max() <= 1e-13 * r["normal_impulse"]


def sphere(mu, e, v, w=(0.0, 0.0, 0.0), C=None):
    """A solid sphere (m = 800 kg, R = 0.6 m) hitting a wall of 1e18 kg at rest
    with normal n = e3; centre velocity v, rate w; C its attitude."""
    m, R = 800.0, 0.6
    wall = 1e18
    C = np.eye(3) if C is None else C
    return ii.impact(
        wall,
        wall * np.eye(3),
        np.zeros(3),
        np.zeros(3),
        m,
        0.4 * m * R * R * np.eye(3),
        C,
        np.asarray(v, float),
        np.asarray(w, float),
        np.array([0.3, -0.2, 0.0]),
        C.T @ np.array([0.0, 0.0, -R]),
        np.array([0.0, 0.0, 2.0]),
        e,
        mu,
    )


@pytest.mark.parametrize("mu", [0.5, 10.0, 1e6])
@pytest.mark.parametrize("e", [0.0, 0.4, 1.0])
def test_sphere_sticking(mu, e):
    """u_t reaches 0 and the cone holds (B⁻¹a = 0 for a sphere): v_t⁺ = 5/7 v_t⁻."""
    vt = np.array([0.03, -0.04, 0.0])
    r = sphere(mu, e, vt + [0, 0, -0.5], C=ii._rotations(np.random.default_rng(1), 1)[0])
    assert np.abs(r["v0"][:2] - 5 / 7 * vt[:2]).max() <= 1e-10 * np.linalg.norm(vt)
    assert abs(r["v0"][2] - 0.5 * e) <= 1e-12 * 0.5
    assert r["modes"][-1] == "stick"
    # with spin: the contact point's tangential velocity is brought to rest
    w = np.array([0.2, 0.1, -0.3])
    r = sphere(mu, e, vt + [0, 0, -0.5], w)
    u_t = r["separation_velocity"][:2]
    assert np.abs(u_t).max() <= 1e-10 * np.linalg.norm(vt)
    u_t_minus = r["u_minus"][:2]
    assert np.abs(r["v0"][:2] - (vt[:2] - 2 / 7 * u_t_minus)).max() <= 1e-10 * np.linalg.norm(vt)


@pytest.mark.parametrize("e", [0.0, 0.4, 1.0])
def test_sphere_sliding_throughout(e):
    """|u_t⁻| > (7/2) μ (1 + e) |v_n⁻|: Δv_t = μ (1 + e) |v_n⁻| against the slip."""
    mu, vn = 0.2, 0.5
    vt = np.array([0.6, 0.8, 0.0])  # |u_t⁻| = 1 > 3.5 * 0.2 * 2 * 0.5 = 0.7
    r = sphere(mu, e, vt + [0, 0, -vn])
    assert r["modes"] == ("slip",)
    dv = vt[:2] - r["v0"][:2]
    assert abs(np.linalg.norm(dv) - mu * (1 + e) * vn) <= 1e-12 * vn
    assert abs(dv[0] * vt[1] - dv[1] * vt[0]) <= 1e-12 and dv @ vt[:2] > 0  # against the slip
    assert abs(r["v0"][2] - e * vn) <= 1e-12 * vn
    assert abs(r["normal_impulse"] - (1 + e) * 800.0 * vn) <= 1e-12 * 800.0 * vn


def test_no_tangential_slip_with_the_cone_holding_is_the_sticking_closed_form():
    d = ii.random_impacts(np.random.default_rng(9), 20)
    for k in range(20):
        c = ii.case(d, k)
        c["normal"] = -unit(ii.pre_contact_velocity(*(c[a] for a in ARGS11)))  # u_t⁻ = 0
        K = ii.collision_matrix(*(c[a] for a in GEOMETRY))
        c["friction"] = 1.5 * ii.cone_ratio(K, c["normal"], 1.0)  # ratio 2/3
        r = ii.impact_case(c)
        assert r["modes"] == ("stick",)
        ref = sticking(c, K, r["u_minus"])
        assert np.abs(-r["impulse"] - ref).max() <= 1e-8 * np.linalg.norm(ref)


def test_no_tangential_slip_outside_the_cone_slips():
    """u_t⁻ = 0 but |B⁻¹a| > μ: the contact cannot hold, slip starts (in the
    direction û with a - μ B û ∥ û), and the δ-regularised law finds it."""
    d = ii.random_impacts(np.random.default_rng(19), 10)
    for k in range(10):
        c = ii.case(d, k)
        c["normal"] = -unit(ii.pre_contact_velocity(*(c[a] for a in ARGS11)))
        K = ii.collision_matrix(*(c[a] for a in GEOMETRY))
        c["friction"] = 0.5 * ii.cone_ratio(K, c["normal"], 1.0)  # ratio 2
        r = ii.impact_case(c)
        assert r["modes"][0] == "reversal" and "stick" not in r["modes"]
        n = unit(c["normal"])
        T = ii._tangent_basis(n)
        B, a = T.T @ K @ T, T.T @ K @ n
        f = T.T @ r["friction_impulse"]  # on M: along the slip direction of m
        uh = f / np.linalg.norm(f)
        resid = a - c["friction"] * B @ uh
        assert abs(resid[0] * uh[1] - resid[1] * uh[0]) <= 1e-6 * np.linalg.norm(a)
        assert resid @ uh > 0
        assert abs(np.linalg.norm(f) - c["friction"] * r["normal_impulse"]) <= (
            1e-8 * r["normal_impulse"] * c["friction"]
        )


def test_rejects_bad_cases():
    c = ii.random_impact(np.random.default_rng(3))
    with pytest.raises(ValueError, match="approach"):
        ii.impact_case({**c, "normal": -np.asarray(c["normal"])})
    for bad in ({"restitution": 1.5}, {"friction": -1.0}, {"friction": np.inf}):
        with pytest.raises(ValueError):
            ii.impact_case({**c, **bad})
