"""Accuracy of the emitted closed forms against a 40-digit reference (issue 9).

Each impulsive phase is also written as the plain linear system of its
governing equations (momentum balances and kinematic conditions, with the
impulse and torque of Eqs. (9), (10), (31), (32) as unknowns).  That system is
solved twice: in 40-digit arithmetic (mpmath, the reference) and in float64
with LAPACK (``numpy.linalg.solve``, the backward-stable baseline).  Every
output of the generated function must be within 30 times the baseline's error
plus 1e-13 of the output's size (LAPACK's typical error where its error at
the given inputs is a lucky outlier, see :func:`check`) -- on valid but
ill-conditioned bodies (principal-moment condition numbers 1 to 1e6, rod-like
so that the triangle inequality holds), mass ratios m/M from 1e-6 to 1e6 (1e-9
to 1e9 for the latch) and random attitudes, 400 seeded cases per phase.  The
maneuver's per-step 3x3 solve (Eq. 17) is held to the same bar, and its
angular momentum about the CMC to 30 times the drift of the independent
two-body formulation.

The bodies, inputs and float64 numbers are the same for all three; the
reference works on the float64 inputs exactly (as rationals), so only the
arithmetic differs.
"""

from __future__ import annotations

import zlib

import mpmath
import numpy as np
import pytest

from docking.engine.loader import load

mp = mpmath.mp.clone() if hasattr(mpmath.mp, "clone") else mpmath.mp
mp.dps = 40

CONDITIONS = (1.0, 1e2, 1e4, 1e6)
FACTOR, FLOOR = 30.0, 1e-13


# ---------------------------------------------------------------- random valid bodies
def rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniformly random rotation matrix (QR of a Gaussian, sign-fixed)."""
    Q, R = np.linalg.qr(rng.standard_normal((3, 3)))
    Q = Q @ np.diag(np.sign(np.diag(R)))
    return Q if np.linalg.det(Q) > 0 else -Q


def inertia(rng: np.random.Generator, mass: float, kappa: float) -> tuple[np.ndarray, float]:
    """A physical inertia tensor with principal-moment condition number ``kappa``.

    Rod-like moments (1/kappa, 1, c) with 1 <= c <= 1 + 1/kappa satisfy the
    triangle inequality; they are scaled by m r_g^2 and turned by a random
    rotation (non-principal axes).  Returns (tensor, r_g)."""
    rg = 10 ** rng.uniform(-1, np.log10(30))
    a = 1.0 / kappa
    moments = np.array([a, 1.0, 1.0 + a * rng.uniform()]) * mass * rg**2
    Q = rotation(rng)
    J = Q @ np.diag(moments) @ Q.T
    return (J + J.T) / 2, rg


def direction(rng: np.random.Generator) -> np.ndarray:
    v = rng.standard_normal(3)
    return v / np.linalg.norm(v)


# ---------------------------------------------------------------- arithmetic in both precisions
def to_mp(x):
    return np.vectorize(lambda v: mp.mpf(float(v)), otypes=[object])(np.asarray(x, dtype=float))


def skew(a) -> np.ndarray:
    z = a[0] * 0
    return np.array([[z, -a[2], a[1]], [a[2], z, -a[0]], [-a[1], a[0], z]], dtype=a.dtype)


def cross(a, b) -> np.ndarray:
    return skew(a) @ b


#: Solve the float64 systems with their unknowns in reverse order (see :func:`_sweep`).
_REVERSED = False


def _mp_lu_solve(A, b) -> list:
    """``mp.lu_solve``'s algorithm (Gauss with its scaled partial pivoting, 10
    guard bits) on lists of rows, skipping the products with exact zeros:
    ``mp.matrix`` indexing took most of this module's time, and the systems
    are mostly zeros."""
    n = len(b)
    with mp.extraprec(10):
        rows = [[mp.mpf(v) for v in row] + [mp.mpf(c)] for row, c in zip(A, b, strict=True)]
        tol = mp.eps * max(sum(abs(rows[i][j]) for i in range(n)) for j in range(n))
        for j in range(n):
            # max |a_kj| / sum_l |a_kl| (a zero a_kj is never the pivot), first on ties
            scaled = {
                k: abs(rows[k][j]) / mp.fsum(abs(v) for v in rows[k][j:n] if v)
                for k in range(j, n)
                if rows[k][j]
            }
            if not scaled:
                raise ZeroDivisionError("matrix is numerically singular")
            k = max(scaled, key=lambda i: (scaled[i], -i))
            rows[j], rows[k] = rows[k], rows[j]
            pivot = rows[j]
            if abs(pivot[j]) <= tol:
                raise ZeroDivisionError("matrix is numerically singular")
            cols = [c for c in range(j + 1, n + 1) if pivot[c]]
            for row in rows[j + 1 :]:
                if row[j]:
                    f = row[j] / pivot[j]
                    for c in cols:
                        row[c] -= f * pivot[c]
        x = [mp.mpf(0)] * n
        for i in reversed(range(n)):
            r = rows[i]
            x[i] = (r[n] - mp.fsum(r[c] * x[c] for c in range(i + 1, n) if r[c])) / r[i]
    return [+v for v in x]  # rounded to the working precision, as mp.lu_solve returns


def solve(A, b, exact: bool) -> np.ndarray:
    if exact:
        return np.array(_mp_lu_solve(A.tolist(), b.tolist()), dtype=object)
    if _REVERSED:  # the same LAPACK solve, the columns (unknowns) listed last to first
        x = np.empty(A.shape[0])
        x[::-1] = np.linalg.solve(A.astype(float)[:, ::-1], b.astype(float))
        return x
    return np.linalg.solve(A.astype(float), b.astype(float))


def reversed_solve(system, d: dict) -> dict:
    """``system(d, False)`` with LAPACK solving the unknowns in reverse order."""
    global _REVERSED  # noqa: PLW0603
    _REVERSED = True
    try:
        return system(d, False)
    finally:
        _REVERSED = False


def norm(x) -> float:
    return float(mp.sqrt(sum(mp.mpf(v) ** 2 for v in np.ravel(x))))


def err(x, ref) -> float:
    return norm(
        np.asarray([mp.mpf(float(a)) - b for a, b in zip(np.ravel(x), np.ravel(ref), strict=True)])
    )


# ---------------------------------------------------------------- the linear systems
def contact_system(d: dict, model: str, exact: bool) -> dict:
    """Eqs. (1)-(4), (9), (10) (prescribed) or (1), (2'), (3), (4'), (9)
    (torque-free) as one linear system, solved; the outputs derived from it."""
    c = (lambda v: to_mp(v)) if exact else (lambda v: np.asarray(v, dtype=float))
    M, m = c(d["M"]), c(d["m"])
    I, i, C = c(d["I"]), c(d["i"]), c(d["C"])
    U0, L0, u0, l0 = c(d["U0"]), c(d["Lambda0"]), c(d["u0"]), c(d["lambda0"])
    P, p = -c(d["main_point"]), -(C @ c(d["rendezvous_point"]))
    qc, nu0 = c(d["qdot_c"]), c(d.get("nu0", np.zeros(3)))
    iM = C @ i @ C.T
    Sig, sig = I @ L0, iM @ l0
    one, zero = np.eye(3, dtype=int).astype(M.dtype), np.zeros((3, 3), dtype=int).astype(M.dtype)
    one = one * (M / M)
    zero = zero * (M * 0)
    n = 18 if model == "prescribed" else 15
    A = np.array([[M * 0] * n for _ in range(n)], dtype=object if exact else float)
    b = np.array([M * 0] * n, dtype=object if exact else float)

    def put(row, col, blk):
        A[row : row + 3, col : col + 3] = blk

    V, v, W, w, J, T = 0, 3, 6, 9, 12, 15
    put(0, V, M * one), put(0, v, m * one)
    b[0:3] = M * U0 + m * u0
    put(6, V, -one), put(6, v, one), put(6, W, -skew(P)), put(6, w, skew(p))
    b[6:9] = qc
    put(12, V, M * one), put(12, J, -one)
    b[12:15] = M * U0
    if model == "prescribed":
        put(3, V, M * skew(P)), put(3, v, m * skew(p)), put(3, W, I), put(3, w, iM)
        b[3:6] = Sig + M * cross(P, U0) + sig + m * cross(p, u0)
        put(9, W, -one), put(9, w, one)
        b[9:12] = nu0
        put(15, W, I), put(15, J, skew(P)), put(15, T, -one)
        b[15:18] = Sig
    else:
        put(3, V, M * skew(P)), put(3, W, I)
        b[3:6] = Sig + M * cross(P, U0)
        put(9, v, m * skew(p)), put(9, w, iM)
        b[9:12] = sig + m * cross(p, u0)
    x = solve(A, b, exact)
    V0, v0, Om0, om0, Ic = x[0:3], x[3:6], x[6:9], x[9:12], x[12:15]
    tau = x[15:18] if model == "prescribed" else np.array([M * 0] * 3)
    qm = (u0 - U0) + cross(p, l0) - cross(P, L0)
    if exact:  # the definition: kinetic energy before minus after
        loss = (
            M * U0.dot(U0)
            + L0.dot(Sig)
            + m * u0.dot(u0)
            + l0.dot(sig)
            - M * V0.dot(V0)
            - Om0.dot(I @ Om0)
            - m * v0.dot(v0)
            - om0.dot(iM @ om0)
        ) / 2
    else:  # the work of the impulses from the LAPACK unknowns (more accurate)
        loss = Ic.dot(qc + qm) / 2 + tau.dot(nu0 + l0 - L0) / 2
    q = p - P
    R, r = -m / (M + m) * q, M / (M + m) * q
    H0c = Sig + sig + M * cross(R, U0) + m * cross(r, u0)
    return {
        "V0": V0, "v0": v0, "Omega0": Om0, "omega0": om0, "impulse": Ic,
        "torque": tau, "energy_loss": np.array([loss]), "H0c": H0c,
    }  # fmt: skip


def latch_system(d: dict, exact: bool) -> dict:
    """Eqs. (29)-(32) as one linear system in (Omega_T^c, U_T, I_L, tau_L)."""
    c = (lambda v: to_mp(v)) if exact else (lambda v: np.asarray(v, dtype=float))
    M, m = c(d["M"]), c(d["m"])
    I, i, C = c(d["I"]), c(d["i"]), c(d["C_T"])
    q, qr, nu, Om, VC = c(d["q_T"]), c(d["qdot_rel_T"]), c(d["nu_T"]), c(d["Omega_T"]), c(d["VC_T"])
    PL = -c(d["latch_point"])
    iM = C @ i @ C.T
    R, r = -m / (M + m) * q, M / (M + m) * q
    qd = qr + cross(Om, q)
    V, v = VC - m / (M + m) * qd, VC + M / (M + m) * qd
    H, h = I @ Om, iM @ (Om + nu)
    one = np.eye(3).astype(object) * (M / M) if exact else np.eye(3)

    def par(x):
        return x.dot(x) * one - np.outer(x, x)

    Jc = I + iM + M * par(R) + m * par(r)
    Hc = H + h + M * cross(R, V - VC) + m * cross(r, v - VC)
    A = np.array([[M * 0] * 12 for _ in range(12)], dtype=object if exact else float)
    b = np.array([M * 0] * 12, dtype=object if exact else float)
    A[0:3, 0:3] = Jc
    b[0:3] = Hc
    A[3:6, 3:6], A[3:6, 0:3] = one, skew(R)
    b[3:6] = VC
    A[6:9, 6:9], A[6:9, 3:6] = one, -M * one
    b[6:9] = -M * V
    A[9:12, 9:12], A[9:12, 0:3], A[9:12, 6:9] = one, -I, -skew(PL)
    b[9:12] = -H
    x = solve(A, b, exact)
    Oc, U, IL, tau = x[0:3], x[3:6], x[6:9], x[9:12]
    mu = M * m / (M + m)
    dW, dw, dq = Om - Oc, Om + nu - Oc, qd - cross(Oc, q)
    loss = (dW.dot(I @ dW) + dw.dot(iM @ dw) + mu * dq.dot(dq)) / 2
    return {
        "OmegaC_T": Oc, "V_T": V, "U_T": U, "R_T": R, "qdot_T": qd, "impulse": IL,
        "torque": tau, "energy_loss": np.array([loss]), "HcT": Hc,
    }  # fmt: skip


def first_integral_system(d: dict, exact: bool) -> dict:
    """Eq. (17) at one instant: J Omega = R(quat)^T H^c - i' nu - mu_r q x q'."""
    c = (lambda v: to_mp(v)) if exact else (lambda v: np.asarray(v, dtype=float))
    M, m = c(d["M"]), c(d["m"])
    I, i, C = c(d["I"]), c(d["i"]), c(d["C"])
    qt, q, qr, nu, Hc = c(d["quat"]), c(d["q"]), c(d["qdot_rel"]), c(d["nu"]), c(d["Hc"])
    w, x, y, z = qt
    Rq = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    iM = C @ i @ C.T
    mu = M * m / (M + m)
    one = np.eye(3).astype(object) * (M / M) if exact else np.eye(3)
    J = I + iM + mu * (q.dot(q) * one - np.outer(q, q))
    b = Rq.T @ Hc - iM @ nu - mu * cross(q, qr)
    return {"Omega": solve(J, b, exact)}


# ---------------------------------------------------------------- random cases
def contact_case(rng: np.random.Generator, kappa: float, model: str) -> dict:
    M = 10 ** rng.uniform(2, 5)
    m = M * 10 ** rng.uniform(-6, 6)
    I, RG = inertia(rng, M, kappa)
    i, rg = inertia(rng, m, kappa)
    d = {
        "M": M, "I": I, "U0": 0.1 * rng.standard_normal(3),
        "Lambda0": 0.01 * rng.standard_normal(3), "m": m, "i": i, "C": rotation(rng),
        "u0": 0.1 * rng.standard_normal(3),
        "lambda0": 0.01 * rng.standard_normal(3),
        "main_point": RG * rng.uniform(0.5, 2) * direction(rng),
        "rendezvous_point": rg * rng.uniform(0.5, 2) * direction(rng),
        "qdot_c": 0.01 * rng.standard_normal(3),
    }  # fmt: skip
    if model == "prescribed":
        d["nu0"] = 0.01 * rng.standard_normal(3)
    return d


def latch_case(rng: np.random.Generator, kappa: float) -> dict:
    M = 10 ** rng.uniform(2, 5)
    m = M * 10 ** rng.uniform(-9, 9)
    I, RG = inertia(rng, M, kappa)
    i, rg = inertia(rng, m, kappa)
    return {
        "M": M, "I": I, "m": m, "i": i, "C_T": rotation(rng),
        "q_T": (RG + rg) * rng.uniform(0.5, 2) * direction(rng),
        "qdot_rel_T": 0.01 * rng.standard_normal(3), "nu_T": 0.01 * rng.standard_normal(3),
        "Omega_T": 0.01 * rng.standard_normal(3), "VC_T": 0.1 * rng.standard_normal(3),
        "latch_point": RG * rng.uniform(0.5, 2) * direction(rng),
    }  # fmt: skip


def maneuver_case(rng: np.random.Generator, kappa: float) -> dict:
    d = latch_case(rng, kappa)
    quat = rng.standard_normal(4)
    return {
        "M": d["M"], "I": d["I"], "m": d["m"], "i": d["i"], "quat": quat / np.linalg.norm(quat),
        "q": d["q_T"], "qdot_rel": d["qdot_rel_T"], "C": d["C_T"], "nu": d["nu_T"],
        "Hc": (d["I"] @ d["Omega_T"]) * rng.uniform(0.5, 2),
    }  # fmt: skip


def evaluate(name: str, d: dict) -> dict:
    gen = load(name)
    args = [np.ravel(np.asarray(d[p[0]], dtype=float)) for p in gen.inputs]
    out = gen.function(*args)
    out = out if isinstance(out, (list, tuple)) else [out]
    return {
        p[0]: np.ravel(np.asarray(o, dtype=float)) for p, o in zip(gen.outputs, out, strict=True)
    }


def perturbed(d: dict, rng: np.random.Generator) -> dict:
    """The inputs, each entry moved by one unit in the last place, up or down at random."""
    out = {}
    for k, v in d.items():
        x = np.asarray(v, dtype=float)
        out[k] = np.nextafter(x, np.where(rng.uniform(size=x.shape) < 0.5, -np.inf, np.inf))
    return out


#: Input perturbations behind LAPACK's typical error (see :func:`check`).
PERTURBATIONS = 5


def check(d: dict, closed: dict, system, where: str) -> tuple[list[str], int, int, int]:
    """The outputs that miss the bar, with their errors; how many outputs
    needed LAPACK's typical error (0 or more); and how many outputs of the
    closed form, and of LAPACK solving the unknowns in reverse order, miss the
    strict bar.

    ``system(d, exact)`` is the linear system of the phase.  The bar is 30x
    the error of LAPACK at the given inputs plus 1e-13 of the output's size.
    LAPACK's error at one input is a sample of its rounding luck: on inputs
    whose float64 digits do not determine the output that well (an exact
    solve of the inputs moved by one ulp already errs by as much)
    it can be 100x below its own typical error.  So an output that misses the
    bar is held to 30x LAPACK's *typical* error instead -- the median over
    ``PERTURBATIONS`` solves of the inputs moved by one ulp, against
    the same reference -- which is what a backward-stable solve guarantees.
    The same LAPACK solve with the unknowns in reverse order (equally
    backward stable) shows how often luck alone misses the strict bar.
    """
    ref, lapack, rev = system(d, True), system(d, False), reversed_solve(system, d)
    bad, typical_used, strict_closed, strict_rev = [], 0, 0, 0
    typical: list[dict] | None = None
    for key, x_ref in ref.items():
        e_c, e_l = err(closed[key], x_ref), err(lapack[key], x_ref)
        size = FLOOR * norm(x_ref)
        strict_rev += not err(rev[key], x_ref) <= FACTOR * e_l + size
        if e_c <= FACTOR * e_l + size:
            continue
        strict_closed += 1
        if typical is None:
            rng = np.random.default_rng(zlib.crc32(where.encode()))
            typical = [system(perturbed(d, rng), False) for _ in range(PERTURBATIONS)]
        e_t = float(np.median([err(t[key], x_ref) for t in typical]))
        typical_used += 1
        if not e_c <= FACTOR * max(e_l, e_t) + size:
            bad.append(
                f"{where} {key}: closed form {e_c:.3g}, LAPACK {e_l:.3g} (typical {e_t:.3g}), "
                f"|ref| {norm(x_ref):.3g}"
            )
    return bad, typical_used, strict_closed, strict_rev


CASES = 100  # per condition number; x4 condition numbers, per phase


def _sweep(seed: int, case, name: str, system) -> None:
    rng = np.random.default_rng(seed)
    bad, typical, strict_closed, strict_rev = [], 0, 0, 0
    for kappa in CONDITIONS:
        for n in range(CASES):
            d = case(rng, kappa)
            miss, used, closed, rev = check(
                d, evaluate(name, d), system, f"kappa={kappa:g} m/M={d['m'] / d['M']:.2g} case {n}"
            )
            bad += miss
            typical += used
            strict_closed += closed
            strict_rev += rev
    print(
        f"{name}: {len(CONDITIONS) * CASES} cases, {typical} outputs on LAPACK's typical error; "
        f"strict bar missed by {strict_closed} outputs of the closed form, {strict_rev} of "
        "LAPACK with the unknowns reversed"
    )
    assert not bad, "\n".join(bad)
    # The strict bar alone, at the given inputs: the closed form misses it no
    # more often than the same backward-stable LAPACK solve, unknowns reordered.
    assert strict_closed <= strict_rev, (strict_closed, strict_rev)


@pytest.mark.parametrize("model", ["prescribed", "torque-free"])
def test_contact_as_accurate_as_lapack(model):
    name = "contact_prescribed" if model == "prescribed" else "contact_torque_free"
    _sweep(
        9001 if model == "prescribed" else 9002,
        lambda rng, kappa: contact_case(rng, kappa, model),
        name,
        lambda d, exact: contact_system(d, model, exact),
    )


def test_the_40_digit_reference_solve_is_mpmaths():
    """The reference solve (:func:`_mp_lu_solve`, mp.lu_solve's algorithm on
    lists) gives mp.lu_solve's answer on ill-conditioned systems that are
    mostly zeros, as the momentum systems are, and on a dense one."""
    rng = np.random.default_rng(9005)
    for density in (0.3, 0.3, 1.0):
        n = 12
        A = rng.normal(size=(n, n)) * (rng.random((n, n)) < density)
        A += np.diag(10.0 ** rng.uniform(-4, 4, n))
        b = rng.normal(size=n)
        got = _mp_lu_solve(A.tolist(), b.tolist())
        want = mp.lu_solve(mp.matrix(A.tolist()), mp.matrix(b.tolist()))
        scale = max(abs(want[k]) for k in range(n))
        assert max(abs(got[k] - want[k]) for k in range(n)) <= mp.mpf(10) ** -38 * scale


def test_latch_as_accurate_as_lapack():
    _sweep(9003, latch_case, "latch", latch_system)


def test_latch_extreme_mass_ratio():
    """The case of the issue: M = 5e7 kg, m = 0.1 kg (38 % torque error before)."""
    rng = np.random.default_rng(9004)
    d = latch_case(rng, 1e2)
    d["M"], d["m"] = 5e7, 0.1
    d["I"] = d["I"] / np.trace(d["I"]) * 5e7 * 30.0
    d["i"] = d["i"] / np.trace(d["i"]) * 0.1 * 0.01
    bad = check(d, evaluate("latch", d), latch_system, "M=5e7 m=0.1")[0]
    assert not bad, "\n".join(bad)


def test_first_integral_solve_as_accurate_as_lapack():
    _sweep(9005, maneuver_case, "maneuver_angular_velocity", first_integral_system)


# ---------------------------------------------------------------- maneuver: H^c conserved
def _independent_hc_drift(d: dict, rtol: float) -> float:
    """Relative drift of H^c over the maneuver of the two-free-body formulation
    (independent/__init__.py, scipy DOP853) at ``rtol``."""
    from scipy.integrate import solve_ivp  # noqa: PLC0415

    import independent as ind  # noqa: PLC0415

    s = ind.from_scenario(d)
    mo = ind.Prescribed(
        s["T"], s["rho"], s["main_point"], s["sT"], s["C0"], s["CT"],
        s["translation"], s["rotation"],
    )  # fmt: skip
    start = mo.at(0.0)
    c = ind.solve_contact(
        s["M"], s["I"], s["m"], s["i"], s["C0"], s["U0"], s["Lambda0"], s["u0"],
        s["lambda0"], s["main_point"], s["rho"], start["sdot"], start["nu"],
    )  # fmt: skip
    bodies = ind.TwoBodies(s["M"], s["I"], s["m"], s["i"], mo, s["forces"], s["g"])
    quat0, omega0 = ind.mat_to_quat(s["C0"]), s["C0"].T @ c["omega0"]
    y0 = np.concatenate([c["V0"], c["v0"], [1, 0, 0, 0], c["Omega0"], quat0, omega0])
    t = np.linspace(0.0, s["T"], 21)
    sol = solve_ivp(bodies.rhs, (0.0, s["T"]), y0, method="DOP853", t_eval=t, rtol=rtol,
                    atol=rtol * 1e-3)  # fmt: skip
    assert sol.success, sol.message
    mu = s["M"] * s["m"] / (s["M"] + s["m"])
    H = []
    for tk, y in zip(t, sol.y.T, strict=True):
        RM, Rm = ind.qmat(y[6:10]), ind.qmat(y[13:17])
        q = RM @ mo.at(tk)["q"]
        H.append(
            RM @ s["I"] @ y[10:13] + Rm @ s["i"] @ y[17:20] + mu * np.cross(q, y[3:6] - y[0:3])
        )
    H = np.array(H)
    return float(np.max(np.linalg.norm(H - H[0], axis=1)) / np.linalg.norm(H[0]))


@pytest.mark.parametrize(
    "kappa, ratio",
    [(1e2, 1.0), (1e4, 1e-3), (1e6, 1e3)],
    ids=["k1e2-r1", "k1e4-r1e-3", "k1e6-r1e3"],
)
def test_maneuver_conserves_hc_as_well_as_two_free_bodies(kappa, ratio):
    """Force-free maneuver: H^c about the CMC (inertial) is constant, Eq. (17).
    Its drift through the runtime -- first integral (default) and Eq. (16)
    integrated for Omega_dot ("rates") -- stays within 30x the drift of the
    independent two-body formulation at the same rtol (plus 1e-13)."""
    import independent as ind  # noqa: PLC0415
    from docking.io.scenario import Scenario  # noqa: PLC0415
    from docking.phases.maneuver import integrate  # noqa: PLC0415
    from docking.phases.simulate import simulate  # noqa: PLC0415

    rtol = 1e-10
    rng = np.random.default_rng(int(np.log10(kappa)) * 10 + 3)
    d = ind.random_scenario(rng, "minimum-jerk", "constant-rate", n_forces=0, gravity=False,
                            samples=21)  # fmt: skip
    M = d["main"]["mass"]
    d["rendezvous"]["mass"] = m = M * ratio
    d["main"]["inertia"] = inertia(rng, M, kappa)[0].tolist()
    d["rendezvous"]["inertia"] = inertia(rng, m, kappa)[0].tolist()
    d["maneuver"]["rtol"] = rtol
    theirs = _independent_hc_drift(d, rtol)
    sc = Scenario.from_dict(d)
    res = simulate(sc)
    c = res.contact
    H0 = np.linalg.norm(c.H0c)
    first = float(np.max(np.linalg.norm(res.maneuver.Hc - c.H0c, axis=1)) / H0)
    rates = integrate(
        main_mass=M, main_inertia=sc.main.inertia, rendezvous_mass=m,
        rendezvous_inertia=sc.rendezvous.inertia, Omega0=c.Omega0,
        VC0=(M * c.V0 + m * c.v0) / (M + m), H0c=c.H0c, motion=sc.motion(), samples=21,
        rtol=rtol, formulation="rates",
    )  # fmt: skip
    drift = float(np.max(np.linalg.norm(rates.Hc - c.H0c, axis=1)) / H0)
    bound = FACTOR * theirs + FLOOR
    print(f"H^c drift: first integral {first:.2e}, rates {drift:.2e}, two free bodies {theirs:.2e}")
    assert first <= bound, (first, theirs)
    assert drift <= bound, (drift, theirs)


# ---------------------------------------------------------------- emitted == paper's arrangement
@pytest.fixture(scope="module")
def forms(derived_forms):
    return derived_forms  # every registered derivation, once a session (tests/conftest.py)


def _chain_values(blocks, outputs, point):
    env = dict(point)
    for blk in blocks:
        for sym, val in blk.pairs():
            env[sym] = val.xreplace(env)  # exact rationals: evaluates as it goes
    return {p.name: [e.xreplace(env) for e in p.flat()] for p in outputs}


def test_emitted_arrangement_equals_the_papers_exactly(forms):
    """Every emitted function has its own stable arrangement (derive proves it
    equal to the paper's chain symbolically when it builds it; the golden test
    keeps generated/ equal to what derive emits).  Independently of those
    proofs: both chains give the same outputs, exactly, at a rational point."""
    import sympy as sp  # noqa: PLC0415

    # The closed forms of the phases (their emitted chain is a separate, stable
    # arrangement); plumbing such as Eq. (12) and the quaternion DCM is emitted as derived.
    phases = {"contact_prescribed", "contact_torque_free", "latch"}
    phases |= {n for n in forms if n.startswith("maneuver_")}
    for name in sorted(phases):
        cf = forms[name]
        assert cf.numeric_blocks is not None, name
        symbols = sorted({s for p in cf.inputs for s in p.value.free_symbols}, key=str)
        point = {s: sp.Rational(3 + 7 * k % 23, 5 + k % 11) for k, s in enumerate(symbols)}
        paper = _chain_values(cf.blocks, cf.outputs, point)
        emitted = _chain_values(cf.emitted_blocks, cf.emitted_outputs, point)
        for key in paper:
            assert all(
                sp.Rational(a) == sp.Rational(b)
                for a, b in zip(paper[key], emitted[key], strict=True)
            ), (
                name,
                key,
            )
