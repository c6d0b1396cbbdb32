"""The ``impact`` contact model (issue 21) against the independent impact.

``docking.contact(..., model="impact", normal=, restitution=, friction=)`` is
checked against ``independent/impact.py``: Stronge's energetic restitution with
a regularised Coulomb law u_t/√(|u_t|² + δ²), integrated in normal-impulse
space by scipy, with K formed as J 𝕄⁻¹ Jᵀ from the 12x12 two-body mass matrix
(tests/test_independent_impact.py holds that reference to the physics).

- 200 seeded random 3-D impacts agree within 1e-6 relative;
- the frictionless closed form P_n = -(1 + e) u⁻·n / (nᵀKn) and its energy
  loss ½(1 - e²)(u⁻·n)² / (nᵀKn), to 1e-12, with K from the independent K;
- a solid sphere on a wall of (practically) infinite mass: sticking gives
  v_t⁺ = 5/7 v_t⁻, sliding throughout Δv_t = μ(1 + e)|v_n⁻|, and v_n⁺ = -e v_n⁻;
- the edge cases: u_t⁻ = 0 with the cone holding is the sticking closed form
  (μ = ∞), μ = 0 the frictionless one, u_t⁻ = 0 outside the cone slips.

Conservation over 1e5 batched impacts is in test_impact_conservation.py, bad
input in test_impact_inputs.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from docking import Vehicle, contact
from independent import impact as ii

N_CASES = 200
TOL = 1e-6
#: Cases whose friction cone is this close to marginal (|B⁻¹a| / μ within 1e-4
#: of 1) and that reach u_t = 0 are not compared: there the regularised law
#: creeps at |u_t| ~ δ / √(1 - ratio²) instead of sticking, and an exact
#: stick/reversal decision and the δ-smoothed one may differ by more than the
#: tolerance.  Away from it the regularisation error is ~δ/|u⁻| = 1e-9
#: (test_independent_impact.test_regularisation_converges).
MARGINAL = 1e-4
GEOMETRY = ("M", "I", "m", "i", "C", "main_point", "rendezvous_point")
ARGS11 = ii.ARGUMENTS[:11]


def call(d: dict, index=None, **override):
    """docking.contact(model="impact") on all cases of ``d`` (``index`` None) or one."""
    d = {**d, **override}

    def sel(key):
        a = np.asarray(d[key], dtype=float)
        return a if index is None else a[index]

    main = Vehicle(sel("M"), sel("I"), sel("U0"), sel("Lambda0"), name="main")
    rdv = Vehicle(sel("m"), sel("i"), sel("u0"), sel("lambda0"), sel("C"), name="rendezvous")
    return contact(
        main,
        rdv,
        main_point=sel("main_point"),
        rendezvous_point=sel("rendezvous_point"),
        model="impact",
        normal=sel("normal"),
        restitution=sel("restitution"),
        friction=sel("friction"),
    )


def unit(x):
    x = np.asarray(x, dtype=float)
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def row(r, name, k):
    """Case k of a batched result field."""
    a = getattr(r, name)
    return a[k] if not isinstance(a, (tuple, str)) else a


def sticking_closed_form(K, u_minus, n, e):
    """μ = ∞: u_n1 = nᵀK⁻¹u⁻ / nᵀK⁻¹n, u⁺ = -e u_n1 n, Π = K⁻¹(u⁺ - u⁻) (on m)."""
    Ki = np.linalg.inv(K)
    un1 = n @ Ki @ u_minus / (n @ Ki @ n)
    u_plus = -e * un1 * n
    return Ki @ (u_plus - u_minus), u_plus


def relative_energy(d: dict) -> np.ndarray:
    """½ u⁻ᵀK⁻¹u⁻ per case: the kinetic energy of the relative motion at the
    contact, the most an impact can dissipate (the scale of energies here)."""
    u = ii.batch_pre_contact_velocity(d)
    out = []
    for k in range(u.shape[0]):
        K = ii.collision_matrix(*(ii.case(d, k)[a] for a in GEOMETRY))
        out.append(0.5 * u[k] @ np.linalg.solve(K, u[k]))
    return np.array(out)


# ---------------------------------------------------------------- random 3-D impacts
@pytest.fixture(scope="module")
def random_batch():
    d = ii.random_impacts(np.random.default_rng(2121), N_CASES)
    refs = [ii.impact_case(ii.case(d, k)) for k in range(N_CASES)]
    return d, refs, call(d)


def compare(c: dict, got: dict, ref: dict) -> dict[str, float]:
    """Relative differences of every output, each on its natural scale."""
    Pi = -ref["impulse"]
    P = np.linalg.norm(Pi)
    us = np.linalg.norm(ref["u_minus"])
    r_M, r_m = np.linalg.norm(c["main_point"]), np.linalg.norm(c["rendezvous_point"])
    dOmega = P * r_M / np.linalg.eigvalsh(c["I"])[0]  # the largest |ΔΩ| this |Π| can give
    domega = P * r_m / np.linalg.eigvalsh(c["i"])[0]
    energy = 0.5 * ref["u_minus"] @ np.linalg.solve(ref["K"], ref["u_minus"])

    def d(name, scale, before=0.0):
        return float(np.max(np.abs((got[name] - before) - (ref[name] - before))) / scale)

    return {
        "impulse": d("impulse", P),
        "normal_impulse": d("normal_impulse", P),
        "friction_impulse": d("friction_impulse", P),
        "V0": d("V0", P / c["M"], c["U0"]),
        "v0": d("v0", P / c["m"], c["u0"]),
        "Omega0": d("Omega0", dOmega, c["Lambda0"]),
        "omega0": d("omega0", domega, c["lambda0"]),
        "separation_velocity": d("separation_velocity", us),
        "relative_velocity": d("relative_velocity", us),
        "relative_angular_velocity": d(
            "relative_angular_velocity", dOmega + domega, c["lambda0"] - c["Lambda0"]
        ),
        "energy_loss": d("energy_loss", energy),
        "energy_loss_friction": d("energy_loss_friction", energy),
    }


def marginal(ref) -> bool:
    return ref["modes"] != ("slip",) and abs(ref["cone_ratio"] - 1) < MARGINAL


def test_random_impacts_agree_with_independent(random_batch):
    d, refs, r = random_batch
    worst, compared = {}, 0
    for k, ref in enumerate(refs):
        if marginal(ref):
            continue
        compared += 1
        got = {name: row(r, name, k) for name in ref if hasattr(r, name)}
        for name, err in compare(ii.case(d, k), got, ref).items():
            assert err <= TOL, f"case {k}: {name} differs by {err:.2e} relative ({ref['modes']})"
            worst[name] = max(worst.get(name, 0.0), err)
    assert compared >= 0.95 * N_CASES
    assert set(worst) >= {"impulse", "energy_loss_friction", "relative_angular_velocity"}


def test_random_impacts_modes(random_batch):
    """The mode sequences, wherever no mode starts within 1e-6 of the impact's
    ends in P_n (there a mode of no length may or may not be listed)."""
    d, refs, r = random_batch
    assert isinstance(r.modes, list) and len(r.modes) == N_CASES
    seen = set()
    for k, ref in enumerate(refs):
        modes = r.modes[k]
        assert isinstance(modes, tuple) and modes
        assert set(modes) <= {"slip", "stick", "reversal"}
        if marginal(ref):
            continue
        P = ref["normal_impulse"]
        starts = ref["mode_impulses"][1:]
        if any(q < 1e-6 * P or q > (1 - 1e-6) * P for q in starts):
            continue
        assert modes == ref["modes"], f"case {k}"
        seen.add(modes)
    assert {("slip",), ("slip", "stick")} <= seen


def test_random_impacts_flags_and_shapes(random_batch):
    d, refs, r = random_batch
    n = unit(d["normal"])
    un = np.einsum("ni,ni->n", r.separation_velocity, n)
    assert r.separating.shape == (N_CASES,) and r.separating.dtype == bool
    # u⁺·n > 0, except where it is roundoff of 0 (e = 0 ends with u_n = 0)
    clear = np.abs(un) > 1e-12 * np.linalg.norm(ii.batch_pre_contact_velocity(d), axis=1)
    assert np.array_equal(r.separating[clear], un[clear] > 0)
    assert r.normal_impulse.shape == (N_CASES,) and np.all(r.normal_impulse > 0)
    for name in ("friction_impulse", "separation_velocity", "relative_velocity", "torque"):
        assert getattr(r, name).shape == (N_CASES, 3)
    assert r.energy_loss_friction.shape == (N_CASES,)
    assert np.array_equal(r.relative_velocity, r.separation_velocity)
    assert np.all(r.torque == 0)
    # the impulse on M: -P_n n plus the (tangential) friction impulse
    P = np.linalg.norm(r.impulse, axis=1)
    assert np.all(
        np.abs(r.impulse - (-r.normal_impulse[:, None] * n + r.friction_impulse)).max(1)
        <= 1e-12 * P
    )
    assert np.all(np.abs(np.einsum("ni,ni->n", r.friction_impulse, n)) <= 1e-12 * P)
    # Coulomb: |friction impulse| <= μ P_n
    assert np.all(
        np.linalg.norm(r.friction_impulse, axis=1)
        <= d["friction"] * r.normal_impulse * (1 + 1e-9) + 1e-12 * P
    )
    # ν0 = ω0 - Ω0
    assert np.allclose(r.relative_angular_velocity, r.omega0 - r.Omega0, rtol=0, atol=1e-15)


def test_one_case_matches_its_batch_row(random_batch):
    d, refs, r = random_batch
    for k in (0, 7, 123):
        one = call(d, k)
        assert isinstance(one.energy_loss, float)
        assert isinstance(one.normal_impulse, float)
        assert isinstance(one.separating, (bool, np.bool_))
        assert isinstance(one.modes, tuple) and one.modes == r.modes[k]
        for name in ("V0", "omega0", "impulse", "friction_impulse", "separation_velocity"):
            a, b = getattr(one, name), getattr(r, name)[k]
            assert np.abs(a - b).max() <= 1e-12 * max(np.abs(b).max(), 1e-300), name
        d1 = one.to_dict()
        assert d1["modes"] == list(one.modes) or d1["modes"] == one.modes
        assert {"normal_impulse", "separating", "energy_loss_friction"} <= set(d1)


# ---------------------------------------------------------------- frictionless
@pytest.mark.parametrize("e", [0.0, 0.35, 1.0, "random"])
def test_frictionless_closed_form(e):
    """P_n = -(1+e) u⁻·n / (nᵀKn), Π = P_n n, loss ½(1-e²)(u⁻·n)²/(nᵀKn), to 1e-12."""
    n_cases = 100
    d = ii.random_impacts(np.random.default_rng(2122), n_cases)
    d["friction"] = np.zeros(n_cases)
    if e != "random":
        d["restitution"] = np.full(n_cases, e)
    r = call(d)
    for k in range(n_cases):
        c = ii.case(d, k)
        K = ii.collision_matrix(*(c[a] for a in GEOMETRY))
        um = ii.pre_contact_velocity(*(c[a] for a in ARGS11))
        n, ek = unit(c["normal"]), c["restitution"]
        un, kn = um @ n, n @ K @ n
        P = -(1 + ek) * un / kn
        scale = -un / kn  # the compression impulse
        assert abs(r.normal_impulse[k] - P) <= 1e-12 * scale
        assert np.abs(r.impulse[k] + P * n).max() <= 1e-12 * scale
        assert np.abs(r.friction_impulse[k]).max() <= 1e-12 * scale
        energy = 0.5 * un * un / kn
        assert abs(r.energy_loss[k] - 0.5 * (1 - ek * ek) * un * un / kn) <= 1e-12 * energy
        assert abs(r.energy_loss_friction[k]) <= 1e-12 * energy
        assert abs(r.separation_velocity[k] @ n + ek * un) <= 1e-12 * abs(un)
        # the tangential relative velocity changes as K n P_n dictates
        u_plus = um + K @ (P * n)
        assert np.abs(r.separation_velocity[k] - u_plus).max() <= 1e-12 * np.linalg.norm(um)


# ---------------------------------------------------------------- the sphere
SPHERE_MASS, SPHERE_RADIUS, WALL = 800.0, 0.6, 1e18


def sphere_case(mu, e, v, w=(0.0, 0.0, 0.0), C=None) -> dict:
    """A solid sphere (800 kg, R = 0.6 m, attitude C) hitting a wall of 1e18 kg
    at rest; normal e3 from the wall into the sphere."""
    C = np.eye(3) if C is None else np.asarray(C, float)
    m, R = SPHERE_MASS, SPHERE_RADIUS
    return {
        "M": WALL,
        "I": WALL * np.eye(3),
        "U0": np.zeros(3),
        "Lambda0": np.zeros(3),
        "m": m,
        "i": 0.4 * m * R * R * np.eye(3),
        "C": C,
        "u0": np.asarray(v, float),
        "lambda0": np.asarray(w, float),
        "main_point": np.array([0.3, -0.2, 0.0]),
        "rendezvous_point": C.T @ np.array([0.0, 0.0, -R]),
        "normal": np.array([0.0, 0.0, 3.0]),  # normalised by the API
        "restitution": e,
        "friction": mu,
    }


def rotation(seed):
    q, r = np.linalg.qr(np.random.default_rng(seed).standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


@pytest.mark.parametrize("e", [0.0, 0.4, 1.0])
@pytest.mark.parametrize("mu", [np.inf, 0.5, 10.0])
def test_sphere_sticking(mu, e):
    """Sticking: v_t⁺ = (5/7) v_t⁻ and v_n⁺ = -e v_n⁻ (closed form for μ = ∞, the
    general path for finite μ that sticks: a sphere has B⁻¹a = 0, inside any cone)."""
    vt, vn = np.array([0.03, -0.04, 0.0]), 0.5
    tol = 1e-12 if mu == np.inf else 1e-10
    r = call(sphere_case(mu, e, vt - [0, 0, vn], C=rotation(4)))
    assert np.abs(r.v0[:2] - 5 / 7 * vt[:2]).max() <= tol * np.linalg.norm(vt)
    assert abs(r.v0[2] - e * vn) <= tol * vn
    assert r.modes[-1] == "stick"
    # spinning: the contact point's tangential velocity is brought to rest,
    # Δv_t = -(2/7) u_t⁻
    w = np.array([0.2, 0.1, -0.3])
    r = call(sphere_case(mu, e, vt - [0, 0, vn], w))
    u_t_minus = (vt + np.cross(w, [0, 0, -SPHERE_RADIUS]))[:2]
    assert np.abs(r.separation_velocity[:2]).max() <= tol * np.linalg.norm(u_t_minus)
    assert np.abs(r.v0[:2] - (vt[:2] - 2 / 7 * u_t_minus)).max() <= tol * np.linalg.norm(u_t_minus)
    # the wall does not move (to 1e-15 of the sphere's velocities)
    assert np.abs(r.V0).max() <= 1e-12


@pytest.mark.parametrize("e", [0.0, 0.4, 1.0])
def test_sphere_sliding_throughout(e):
    """|u_t⁻| > (7/2) μ (1 + e) |v_n⁻|: Δv_t = μ (1 + e)|v_n⁻| against the slip, v_n⁺ = -e v_n⁻."""
    mu, vn = 0.2, 0.5
    vt = np.array([0.6, 0.8, 0.0])  # |u_t⁻| = 1 > 3.5 * 0.2 * 2 * 0.5
    r = call(sphere_case(mu, e, vt - [0, 0, vn]))
    assert r.modes == ("slip",)
    dv = vt[:2] - r.v0[:2]
    assert abs(np.linalg.norm(dv) - mu * (1 + e) * vn) <= 1e-10 * vn
    assert abs(dv[0] * vt[1] - dv[1] * vt[0]) <= 1e-10 * vn and dv @ vt[:2] > 0
    assert abs(r.v0[2] - e * vn) <= 1e-10 * vn
    assert abs(r.normal_impulse - (1 + e) * SPHERE_MASS * vn) <= 1e-10 * SPHERE_MASS * vn
    # all the work lost to friction: μ ∫|u_t| dP_n, with |u_t| falling linearly
    P, ut = (1 + e) * SPHERE_MASS * vn, np.linalg.norm(vt)
    drop = 3.5 * mu * P / SPHERE_MASS  # K_tt = (1/m)(1 + m R² / (2/5 m R²)) = 7 / (2m)
    friction = mu * P * (ut - drop / 2)
    assert abs(r.energy_loss_friction - friction) <= 1e-10 * friction


# ---------------------------------------------------------------- edge cases
def head_on(seed, n_cases, ratio):
    """Random cases with u_t⁻ = 0 (n = -û⁻) and μ = |B⁻¹a| / ratio."""
    d = ii.random_impacts(np.random.default_rng(seed), n_cases)
    u = ii.batch_pre_contact_velocity(d)
    d["normal"] = -unit(u)
    K = [ii.collision_matrix(*(ii.case(d, k)[a] for a in GEOMETRY)) for k in range(n_cases)]
    d["friction"] = np.array(
        [ii.cone_ratio(K[k], d["normal"][k], 1.0) / ratio for k in range(n_cases)]
    )
    return d, K, u


def test_no_tangential_velocity_inside_the_cone_is_the_sticking_closed_form():
    """u_t⁻ = 0 and |B⁻¹a| ≤ μ: the general path sticks from the start, and
    equals μ = ∞ (the sticking closed form) and the independent integration."""
    n_cases = 30
    d, K, u = head_on(2123, n_cases, ratio=0.7)
    r, rough = call(d), call(d, friction=np.full(n_cases, np.inf))
    for k in range(n_cases):
        n, e = d["normal"][k], d["restitution"][k]
        Pi, u_plus = sticking_closed_form(K[k], u[k], n, e)
        P = np.linalg.norm(Pi)
        assert np.abs(-rough.impulse[k] - Pi).max() <= 1e-10 * P, k
        assert np.abs(rough.separation_velocity[k] - u_plus).max() <= 1e-10 * np.linalg.norm(u[k])
        assert np.abs(r.impulse[k] - rough.impulse[k]).max() <= 1e-8 * P, k
        assert r.modes[k] == ("stick",) and rough.modes[k] == ("stick",)
        ref = ii.impact_case(ii.case(d, k))
        assert np.abs(r.impulse[k] - ref["impulse"]).max() <= TOL * P
    # μ = ∞ loses no energy to friction (it never slips)
    assert np.all(np.abs(rough.energy_loss_friction) <= 1e-12 * np.abs(rough.energy_loss).max())


def test_no_tangential_velocity_outside_the_cone_slips():
    """u_t⁻ = 0 and |B⁻¹a| > μ: slip starts at once (in the direction û with
    a - μBû ∥ û); against the independent integration."""
    n_cases = 20
    d, K, u = head_on(2124, n_cases, ratio=2.0)
    r = call(d)
    for k in range(n_cases):
        c = ii.case(d, k)
        ref = ii.impact_case(c)
        assert "stick" not in r.modes[k]
        got = {name: row(r, name, k) for name in ref if hasattr(r, name)}
        for name, err in compare(c, got, ref).items():
            assert err <= TOL, f"case {k}: {name} {err:.2e}"
        # full slip: |friction impulse| = μ P_n
        assert np.linalg.norm(r.friction_impulse[k]) == pytest.approx(
            d["friction"][k] * r.normal_impulse[k], rel=1e-9
        )


def test_zero_friction_is_frictionless_and_zero_restitution_ends_at_compression():
    n_cases = 40
    d = ii.random_impacts(np.random.default_rng(2125), n_cases)
    d["friction"] = np.zeros(n_cases)
    r = call(d)
    energy = relative_energy(d)
    assert np.all(np.abs(r.energy_loss_friction) <= 1e-12 * energy)
    assert np.all(np.abs(r.friction_impulse).max(1) <= 1e-12 * r.normal_impulse)
    d["restitution"] = np.zeros(n_cases)
    r0 = call(d)
    n = unit(d["normal"])
    us = np.linalg.norm(ii.batch_pre_contact_velocity(d), axis=1)
    assert np.all(np.abs(np.einsum("ni,ni->n", r0.separation_velocity, n)) <= 1e-12 * us)
    assert not np.any(
        r0.separating & (np.einsum("ni,ni->n", r0.separation_velocity, n) > 1e-12 * us)
    )
    # e = 0 with friction: the impact ends where compression does (u_n⁺ = 0)
    d["friction"] = ii.random_impacts(np.random.default_rng(1), n_cases)["friction"]
    r1 = call(d)
    assert np.all(np.abs(np.einsum("ni,ni->n", r1.separation_velocity, n)) <= 1e-10 * us)


def test_grazing_and_heavy_bodies_agree_with_independent():
    """Near-grazing approach (tan θ = 10) and a 1e3 mass ratio, sliding or sticking."""
    rng = np.random.default_rng(2126)
    d = ii.random_impacts(rng, 12)
    d["M"] = np.full(12, 1e4)
    d["m"] = np.full(12, 10.0)
    u = ii.batch_pre_contact_velocity(d)
    uh = unit(u)
    w = unit(np.cross(uh, rng.normal(size=(12, 3))))
    d["normal"] = -uh * np.cos(1.47) + w * np.sin(1.47)
    d["friction"] = np.linspace(0.05, 2.0, 12)
    r = call(d)
    for k in range(12):
        c = ii.case(d, k)
        ref = ii.impact_case(c)
        if marginal(ref):
            continue
        got = {name: row(r, name, k) for name in ref if hasattr(r, name)}
        for name, err in compare(c, got, ref).items():
            assert err <= TOL, f"case {k}: {name} {err:.2e}"
