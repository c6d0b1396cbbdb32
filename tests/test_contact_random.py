"""Seeded random 3-D contacts against an independent formulation, and the physics.

The independent formulation is written here from the paper: Eqs. (1)-(4)
(prescribed) or the appendix equations (torque-free) assembled as one 12x12
linear system per case in the unknowns [V0, v0, Omega0, omega0] and solved by
numpy (after scaling rows and columns, since the mass ratios span 1e-3..1e3).
Every case is also checked against conservation laws and Eqs. (3), (4), (9),
(10) applied to each vehicle, with nothing taken from the runtime but its
outputs.
"""

from __future__ import annotations

import numpy as np
import pytest

from docking import Vehicle, contact

N_CASES = 200
TOL = 1e-10
MODELS = ("prescribed", "torque-free")


# --------------------------------------------------------------------------
# Random cases


def random_rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    q, r = np.linalg.qr(rng.standard_normal((n, 3, 3)))
    q = q * np.sign(np.diagonal(r, axis1=1, axis2=2))[:, None, :]
    q[np.linalg.det(q) < 0, :, 0] *= -1
    return q


def random_inertias(rng: np.random.Generator, n: int, mass: np.ndarray) -> np.ndarray:
    """Principal moments obeying the triangle inequality, in random axes."""
    size = 10 ** rng.uniform(-0.5, 1.0, n)  # radius of gyration [m]
    x, y = rng.uniform(0.2, 1.0, (2, n))
    z = rng.uniform(np.abs(x - y), x + y)
    moments = np.stack([x, y, z], axis=1)[:, rng.permutation(3)]
    r = random_rotations(rng, n)
    return np.einsum("nij,nj,nkj->nik", r, moments * (mass * size**2)[:, None], r)


def random_cases(n: int, seed: int) -> dict[str, np.ndarray]:
    """Masses log-uniform, m/M log-uniform in 1e-3..1e3, everything else random."""
    rng = np.random.default_rng(seed)
    M = 10 ** rng.uniform(1, 5, n)
    m = M * 10 ** rng.uniform(-3, 3, n)
    return {
        "M": M,
        "I": random_inertias(rng, n, M),
        "U0": rng.normal(0, 1, (n, 3)),
        "Lambda0": rng.normal(0, 0.1, (n, 3)),
        "m": m,
        "i": random_inertias(rng, n, m),
        "C": random_rotations(rng, n),
        "u0": rng.normal(0, 1, (n, 3)),
        "lambda0": rng.normal(0, 0.1, (n, 3)),
        "main_point": rng.normal(0, 3, (n, 3)),
        "rendezvous_point": rng.normal(0, 3, (n, 3)),
        "qdot_c": rng.normal(0, 0.1, (n, 3)),
        "nu0": rng.normal(0, 0.05, (n, 3)),
    }


def call(d: dict, model: str, index=None):
    """docking.phases.contact on all cases (``index`` None) or on one case."""
    sel = (lambda a: a) if index is None else (lambda a: a[index])
    main = Vehicle(sel(d["M"]), sel(d["I"]), sel(d["U0"]), sel(d["Lambda0"]), name="main")
    rdv = Vehicle(
        sel(d["m"]), sel(d["i"]), sel(d["u0"]), sel(d["lambda0"]), sel(d["C"]), name="rendezvous"
    )
    extra = {"relative_angular_velocity": sel(d["nu0"])} if model == "prescribed" else {}
    return contact(
        main,
        rdv,
        main_point=sel(d["main_point"]),
        rendezvous_point=sel(d["rendezvous_point"]),
        relative_velocity=sel(d["qdot_c"]),
        model=model,
        **extra,
    )


# --------------------------------------------------------------------------
# Independent formulation


def skew(v: np.ndarray) -> np.ndarray:
    s = np.zeros(v.shape[:-1] + (3, 3))
    s[..., 0, 1], s[..., 0, 2], s[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    s[..., 1, 0], s[..., 2, 0], s[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return s


def geometry(d: dict):
    C = d["C"]
    iM = C @ d["i"] @ np.swapaxes(C, -1, -2)  # m's inertia in main axes
    P = -d["main_point"]  # contact point -> M's mass centre
    p = -np.einsum("...ij,...j->...i", C, d["rendezvous_point"])  # contact point -> m's
    return iM, P, p


def mv(A, x):
    return np.einsum("...ij,...j->...i", A, x)


def reference(d: dict, model: str) -> dict[str, np.ndarray]:
    """Solve Eqs. (1)-(4), or (1), (3) and each vehicle's angular momentum
    about the contact point (appendix), as 12x12 systems."""
    n = d["M"].shape[0]
    M, m = d["M"][:, None, None], d["m"][:, None, None]
    iM, P, p = geometry(d)
    eye = np.broadcast_to(np.eye(3), (n, 3, 3))
    A = np.zeros((n, 12, 12))
    b = np.zeros((n, 12))
    # (1) M V0 + m v0 = M U0 + m u0
    A[:, 0:3, 0:3], A[:, 0:3, 3:6] = M * eye, m * eye
    b[:, 0:3] = d["M"][:, None] * d["U0"] + d["m"][:, None] * d["u0"]
    # (3) (v0 + p x omega0) - (V0 + P x Omega0) = qdot_c
    A[:, 6:9, 0:3], A[:, 6:9, 3:6] = -eye, eye
    A[:, 6:9, 6:9], A[:, 6:9, 9:12] = -skew(P), skew(p)
    b[:, 6:9] = d["qdot_c"]
    about_c_M = mv(d["I"], d["Lambda0"]) + d["M"][:, None] * np.cross(P, d["U0"])
    about_c_m = mv(iM, d["lambda0"]) + d["m"][:, None] * np.cross(p, d["u0"])
    if model == "prescribed":
        # (2) system angular momentum about the contact point; (4) omega0 - Omega0 = nu0
        A[:, 3:6, 0:3], A[:, 3:6, 3:6] = M * skew(P), m * skew(p)
        A[:, 3:6, 6:9], A[:, 3:6, 9:12] = d["I"], iM
        b[:, 3:6] = about_c_M + about_c_m
        A[:, 9:12, 6:9], A[:, 9:12, 9:12] = -eye, eye
        b[:, 9:12] = d["nu0"]
    else:
        A[:, 3:6, 0:3], A[:, 3:6, 6:9] = M * skew(P), d["I"]
        b[:, 3:6] = about_c_M
        A[:, 9:12, 3:6], A[:, 9:12, 9:12] = m * skew(p), iM
        b[:, 9:12] = about_c_m
    # Equilibrate (Ruiz scaling): the raw systems mix masses 1e3 apart.
    r_tot, c_tot = np.ones((n, 12)), np.ones((n, 12))
    for _ in range(8):
        r = np.sqrt(np.abs(A).max(axis=2))
        c = np.sqrt(np.abs(A).max(axis=1))
        A = A / r[:, :, None] / c[:, None, :]
        r_tot, c_tot = r_tot * r, c_tot * c
    x = np.linalg.solve(A, (b / r_tot)[..., None])[..., 0] / c_tot
    return {"V0": x[:, 0:3], "v0": x[:, 3:6], "Omega0": x[:, 6:9], "omega0": x[:, 9:12]}


# --------------------------------------------------------------------------
# Physics checks, on batches


def rel(a, b, scale=None) -> np.ndarray:
    """Per-case max |a - b| over the last axis, relative to ``scale`` (default |b|)."""
    a, b = np.asarray(a), np.asarray(b)
    s = np.max(np.abs(b), axis=-1) if scale is None else np.asarray(scale)
    return np.max(np.abs(a - b), axis=-1) / s


def norm(x) -> np.ndarray:
    return np.linalg.norm(x, axis=-1)


def kinetic(mass, inertia, v, w):
    return 0.5 * (mass * np.sum(v * v, -1) + np.sum(w * mv(inertia, w), -1))


def check_physics(d: dict, r, model: str) -> None:
    """Conservation laws, kinematics, Eqs. (9)-(10) for each vehicle, H0c and energy."""
    iM, P, p = geometry(d)
    M, m = d["M"][:, None], d["m"][:, None]
    U0, u0, L0, l0 = d["U0"], d["u0"], d["Lambda0"], d["lambda0"]
    V0, v0, W0, w0 = r.V0, r.v0, r.Omega0, r.omega0
    imp, tau = r.impulse, r.torque
    # Momentum scales: what the impulse is measured against.
    p_scale = norm(M * U0) + norm(m * u0) + norm(imp)
    # linear momentum, Eq. (1)
    assert np.all(rel(M * V0 + m * v0, M * U0 + m * u0, p_scale) < TOL)
    # angular momenta about the contact point, per vehicle
    H_M = (mv(d["I"], W0) + M * np.cross(P, V0), mv(d["I"], L0) + M * np.cross(P, U0))
    H_m = (mv(iM, w0) + m * np.cross(p, v0), mv(iM, l0) + m * np.cross(p, u0))
    h_scale = (
        norm(mv(d["I"], L0))
        + norm(mv(iM, l0))
        + norm(M * np.cross(P, U0))
        + norm(m * np.cross(p, u0))
        + norm(mv(d["I"], W0))
        + norm(mv(iM, w0))
    )
    if model == "prescribed":
        assert np.all(rel(H_M[0] + H_m[0], H_M[1] + H_m[1], h_scale) < TOL)
    else:
        assert np.all(rel(H_M[0], H_M[1], h_scale) < TOL)
        assert np.all(rel(H_m[0], H_m[1], h_scale) < TOL)
    # kinematic conditions (3), (4)
    v_scale = (
        norm(V0) + norm(v0) + norm(np.cross(P, W0)) + norm(np.cross(p, w0)) + norm(d["qdot_c"])
    )
    qdot = (v0 + np.cross(p, w0)) - (V0 + np.cross(P, W0))
    assert np.all(rel(qdot, d["qdot_c"], v_scale) < TOL)
    if model == "prescribed":
        assert np.all(rel(w0 - W0, d["nu0"], norm(W0) + norm(w0)) < TOL)
    # Eq. (9) on M, and with the opposite sign on m
    assert np.all(rel(imp, M * (V0 - U0), p_scale) < TOL)
    assert np.all(rel(-imp, m * (v0 - u0), p_scale) < TOL)
    # Eq. (10) on M (about its mass centre), and -I_c, -tau_c on m (about its own)
    t_scale = h_scale + norm(np.cross(imp, P)) + norm(np.cross(imp, p))
    assert np.all(rel(mv(d["I"], L0) + np.cross(imp, P) + tau, mv(d["I"], W0), t_scale) < TOL)
    assert np.all(rel(mv(iM, l0) + np.cross(-imp, p) - tau, mv(iM, w0), t_scale) < TOL)
    if model == "torque-free":
        assert np.all(norm(tau) / t_scale < TOL)
    # H0c: about the CMC, before and after (R, r: the mass centres from the CMC)
    q = p - P
    R, rr = -m / (M + m) * q, M / (M + m) * q
    H_before = mv(d["I"], L0) + mv(iM, l0) + M * np.cross(R, U0) + m * np.cross(rr, u0)
    H_after = mv(d["I"], W0) + mv(iM, w0) + M * np.cross(R, V0) + m * np.cross(rr, v0)
    assert np.all(rel(r.H0c, H_before, h_scale) < TOL)
    assert np.all(rel(r.H0c, H_after, h_scale) < TOL)
    # energy lost = kinetic energy before - after
    T0 = kinetic(d["M"], d["I"], U0, L0) + kinetic(d["m"], iM, u0, l0)
    T1 = kinetic(d["M"], d["I"], V0, W0) + kinetic(d["m"], iM, v0, w0)
    assert np.all(np.abs(r.energy_loss - (T0 - T1)) / (T0 + T1) < TOL)


# --------------------------------------------------------------------------
# Tests


@pytest.fixture(scope="module", params=MODELS)
def model(request):
    return request.param


@pytest.fixture(scope="module")
def batch(model):
    d = random_cases(N_CASES, seed=20250 + MODELS.index(model))
    return d, call(d, model)


def test_matches_the_independent_12x12_solve(model, batch):
    d, r = batch
    ref = reference(d, model)
    for name in ("V0", "v0", "Omega0", "omega0"):
        err = rel(getattr(r, name), ref[name])
        assert np.all(err < TOL), f"{name}: worst relative error {err.max():.2e}"


def test_conservation_kinematics_and_loads(model, batch):
    d, r = batch
    check_physics(d, r, model)


def test_single_calls_agree_with_the_batch(model, batch):
    d, r = batch
    for k in (0, 17, 101, N_CASES - 1):
        one = call(d, model, k)
        for name, value in one.to_dict().items():
            np.testing.assert_allclose(value, getattr(r, name)[k], rtol=1e-13, atol=0)


def test_mass_ratio_range_is_covered(batch):
    d, _ = batch
    eps = d["m"] / d["M"]
    assert eps.min() < 3e-3 and eps.max() > 3e2


# --------------------------------------------------------------------------
# Edge cases


def rigid_motion(d: dict) -> dict:
    """Both vehicles already moving as one rigid body: m's mass centre moves
    with M's frame (same angular velocity, u0 = U0 + Lambda0 x q), and nothing
    is prescribed relative to it (qdot_c = 0, nu0 = 0)."""
    d = dict(d)
    _, P, p = geometry(d)
    d["lambda0"] = d["Lambda0"]
    d["u0"] = d["U0"] + np.cross(d["Lambda0"], p - P)
    d["qdot_c"] = np.zeros_like(d["qdot_c"])
    d["nu0"] = np.zeros_like(d["nu0"])
    return d


def test_nothing_changes_when_nothing_must(model):
    d = rigid_motion(random_cases(50, seed=7))
    r = call(d, model)
    scale = norm(d["M"][:, None] * d["U0"]) + norm(d["m"][:, None] * d["u0"])
    assert np.all(norm(r.impulse) / scale < 1e-12)
    for name, before in (("V0", "U0"), ("v0", "u0"), ("Omega0", "Lambda0"), ("omega0", "lambda0")):
        assert np.all(rel(getattr(r, name), d[before], norm(d[before]) + 1e-300) < 1e-12)
    assert np.all(norm(r.torque) / (norm(r.H0c) + 1e-300) < 1e-12)
    T = kinetic(d["M"], d["I"], d["U0"], d["Lambda0"])
    assert np.all(np.abs(r.energy_loss) / T < 1e-12)


def test_identical_velocities_no_rotation(model):
    d = random_cases(20, seed=8)
    d["u0"] = d["U0"].copy()
    for key in ("Lambda0", "lambda0", "qdot_c", "nu0"):
        d[key] = np.zeros_like(d[key])
    r = call(d, model)
    assert np.all(r.impulse == 0) or np.all(
        norm(r.impulse) < 1e-13 * norm(d["m"][:, None] * d["u0"])
    )
    np.testing.assert_allclose(r.V0, d["U0"], rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(r.Omega0, 0, atol=1e-15)


def test_tiny_rendezvous_vehicle_leaves_main_unchanged(model):
    """eps -> 0: M's state changes by O(eps); m follows the prescribed relative
    motion as if M were infinitely massive."""
    d = random_cases(50, seed=9)
    d["m"] = d["M"] * 1e-12
    d["i"] = d["i"] / np.max(np.abs(d["i"]), axis=(1, 2))[:, None, None] * d["m"][:, None, None]
    r = call(d, model)
    assert np.all(rel(r.V0, d["U0"], norm(d["U0"])) < 1e-6)
    assert np.all(rel(r.Omega0, d["Lambda0"], norm(d["Lambda0"])) < 1e-6)
    check_physics(d, r, model)
    if model == "prescribed":
        # The limit: M's motion is untouched, m moves as prescribed relative to it.
        _, P, p = geometry(d)
        w0 = d["Lambda0"] + d["nu0"]
        v0 = d["U0"] + np.cross(P, d["Lambda0"]) - np.cross(p, w0) + d["qdot_c"]
        assert np.all(rel(r.v0, v0, norm(v0)) < 1e-6)
        np.testing.assert_allclose(r.omega0, w0, rtol=1e-6, atol=1e-12)


def test_huge_rendezvous_vehicle(model):
    """eps -> inf: now m is the one that barely notices."""
    d = random_cases(50, seed=10)
    d["m"] = d["M"] * 1e12
    d["i"] = d["i"] / np.max(np.abs(d["i"]), axis=(1, 2))[:, None, None] * d["m"][:, None, None]
    r = call(d, model)
    assert np.all(rel(r.v0, d["u0"], norm(d["u0"])) < 1e-6)
    assert np.all(rel(r.omega0, d["lambda0"], norm(d["lambda0"])) < 1e-6)
    check_physics(d, r, model)


def test_contact_at_the_main_mass_centre(model):
    """P = 0.  In the torque-free model the impulse then has no lever arm on
    M, so M's angular velocity is unchanged."""
    d = random_cases(50, seed=11)
    d["main_point"] = np.zeros_like(d["main_point"])
    r = call(d, model)
    ref = reference(d, model)
    for name in ("V0", "v0", "Omega0", "omega0"):
        assert np.all(rel(getattr(r, name), ref[name]) < TOL)
    check_physics(d, r, model)
    if model == "torque-free":
        np.testing.assert_allclose(r.Omega0, d["Lambda0"], rtol=1e-12, atol=1e-15)


def test_contact_at_the_rendezvous_mass_centre(model):
    d = random_cases(50, seed=12)
    d["rendezvous_point"] = np.zeros_like(d["rendezvous_point"])
    r = call(d, model)
    ref = reference(d, model)
    for name in ("V0", "v0", "Omega0", "omega0"):
        assert np.all(rel(getattr(r, name), ref[name]) < TOL)
    check_physics(d, r, model)
    if model == "torque-free":
        np.testing.assert_allclose(r.omega0, d["lambda0"], rtol=1e-12, atol=1e-15)


def test_principal_axes_and_parallel_vehicles(model):
    """Diagonal inertias and C = 1: the special case most hand calculations use."""
    d = random_cases(50, seed=13)
    for key in ("I", "i"):
        d[key] = np.einsum("nii->ni", d[key])[:, :, None] * np.eye(3)
    d["C"] = np.broadcast_to(np.eye(3), (50, 3, 3)).copy()
    r = call(d, model)
    ref = reference(d, model)
    for name in ("V0", "v0", "Omega0", "omega0"):
        assert np.all(rel(getattr(r, name), ref[name]) < TOL)
    check_physics(d, r, model)


def test_prescribed_impulse_is_linear_in_the_prescribed_rates():
    """Eqs. (1)-(4) are linear: the impulse for (qdot_c, nu0) is the impulse
    with none prescribed plus the response to each, separately."""
    d = random_cases(30, seed=14)
    zero = {**d, "qdot_c": 0 * d["qdot_c"], "nu0": 0 * d["nu0"]}
    only_q = {**zero, "qdot_c": d["qdot_c"]}
    only_nu = {**zero, "nu0": d["nu0"]}
    r, r0, rq, rn = (call(x, "prescribed") for x in (d, zero, only_q, only_nu))
    combined = rq.impulse + rn.impulse - r0.impulse
    assert np.all(rel(r.impulse, combined, norm(r.impulse) + norm(r0.impulse)) < 1e-9)
