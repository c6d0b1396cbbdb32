"""Latching, Eqs. (23)-(33): the derived closed forms against the paper and
against an independent formulation.

- Symbolic: the general 3-D latch specialised to Example 1 (Eqs. 47, 48 and
  the impulse and torque below them) and Example 2 (Eqs. 57-60), chained from
  the derived maneuver (Ω_T from Eqs. 40 and 53 at t = T), compared with the
  formulas the paper prints.
- Numeric, seeded random 3-D cases: the latch as a plain linear impulsive
  system (both bodies, unknown I_L and τ_L, rigid afterwards); linear and
  angular momentum conserved; zero relative rates give zero impulse; and the
  public :func:`docking.phases.latch` wrapper (validation, batching).
"""

import numpy as np
import pytest
import sympy as sp

from derive.examples import EX1, EX2, example_1_latch, example_2_latch
from docking import InputError, Vehicle
from docking.engine.batch import evaluate
from docking.engine.loader import load
from docking.phases.latch import latch
from tests.conftest import SHARED_DERIVATION_GROUP

# On the worker of the session's derivation (tests/conftest.py): the paper's
# examples (derive.examples, functools-cached) are derived there for the
# LaTeX document already, so these tests read them instead of deriving again.
pytestmark = pytest.mark.xdist_group(SHARED_DERIVATION_GROUP)


def _result(results, name):
    return next(r for r in results if r.name == name).derived


def _zero(expr) -> bool:
    expr = sp.Matrix(expr) if isinstance(expr, (list, sp.MatrixBase)) else expr
    if isinstance(expr, sp.MatrixBase):
        return all(sp.simplify(e) == 0 for e in expr)
    return sp.simplify(expr) == 0


# --------------------------------------------------------------------------
# Example 1, Eqs. (47)-(48)


def test_example_1_latch_eq47_eq48():
    e = EX1
    res = example_1_latch()
    H0c = e.I * e.lambda_0
    Omega_T = H0c / (2 * e.I + e.M * e.D**2 / 2)
    assert _zero(_result(res, "Omega_T") - Omega_T)  # Eq. (40) at T, quoted under Eq. (43)
    assert _zero(_result(res, "OmegaC_T") - Omega_T)  # Eq. (47)
    assert _zero(_result(res, "qdot_T") - sp.Matrix([Omega_T * e.D, e.nu]))  # Eq. (48)
    assert _zero(_result(res, "R_T") - sp.Matrix([0, e.D / 2]))  # Eq. (48)
    assert _zero(_result(res, "impulse") - sp.Matrix([0, e.M * e.nu / 2]))
    assert _zero(_result(res, "torque") - (-e.M * e.nu * e.a / 2))


# --------------------------------------------------------------------------
# Example 2, Eqs. (57)-(60)


def test_example_2_latch_eq57_to_eq60():
    e = EX2
    res = example_2_latch()
    mu_r = e.m / (1 + e.m / e.M)
    eps = e.m / e.M
    IcT = e.I + e.i + mu_r * (e.a + e.b) ** 2  # I^c(t) of Eq. (53) at delta = 0
    i_T = e.i + mu_r * e.b * (e.a + e.b)
    H0c = -mu_r * (e.a * e.u_0 + e.b * e.U_0) * sp.sin(e.delta_0)
    Omega_T = _result(res, "Omega_T")
    assert _zero(IcT * Omega_T - (i_T * e.mu_0 + H0c))  # Eq. (59)
    assert _zero(_result(res, "OmegaC_T") - H0c / IcT)  # Eq. (57)
    assert _zero(
        _result(res, "qdot_T") - sp.Matrix([0, e.b * e.mu_0 - (e.a + e.b) * Omega_T])
    )  # Eq. (58)
    assert _zero(_result(res, "R_T") - sp.Matrix([eps / (1 + eps) * (e.a + e.b), 0]))
    impulse = sp.Matrix([0, mu_r * (e.mu_0 / IcT) * (e.b * e.I - e.a * e.i)])  # Eq. (60)
    torque = -(e.mu_0 / IcT) * (e.I * e.i + mu_r * (e.b**2 * e.I + e.a**2 * e.i))
    assert _zero(_result(res, "impulse") - impulse)
    assert _zero(_result(res, "torque") - torque)


# --------------------------------------------------------------------------
# Random 3-D cases


def _skew(a):
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def _inertia(rng):
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return Q @ np.diag(rng.uniform(1.0, 2.0, 3)) @ Q.T * rng.uniform(10, 1000)


def _rotation(rng):
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q @ np.diag(np.sign(np.diag(R)))
    return Q if np.linalg.det(Q) > 0 else -Q


def _random_case(rng):
    return {
        "M": rng.uniform(100, 5000),
        "I": _inertia(rng),
        "m": rng.uniform(50, 3000),
        "i": _inertia(rng),
        "C_T": _rotation(rng),
        "q_T": rng.normal(size=3) * 3,
        "qdot_rel_T": rng.normal(size=3) * 0.1,
        "nu_T": rng.normal(size=3) * 0.02,
        "Omega_T": rng.normal(size=3) * 0.05,
        "VC_T": rng.normal(size=3),
        "latch_point": rng.normal(size=3) * 2,
    }


def _latch(case):
    gen = load("latch")
    return evaluate(gen, {k: case[k] for k, _, _ in gen.inputs}, None)


def _before(c):
    """Velocities before latching from the CMC definition (main axes at T)."""
    M, m, q = c["M"], c["m"], c["q_T"]
    qdot = c["qdot_rel_T"] + np.cross(c["Omega_T"], q)
    V = c["VC_T"] - m / (M + m) * qdot
    v = c["VC_T"] + M / (M + m) * qdot
    return V, v, c["Omega_T"] + c["nu_T"]


def _independent(c):
    """The latch as an impulsive linear system of both bodies.  Unknowns: U, u,
    Ω^c, I_L (on M, at the latch point), τ_L (on M); m gets -I_L and -τ_L.
    Impulse-momentum for each body about its own mass centre, then the rigid
    condition u = U + Ω^c x q."""
    M, m, I, q, cL = c["M"], c["m"], c["I"], c["q_T"], c["latch_point"]
    iM = c["C_T"] @ c["i"] @ c["C_T"].T
    V, v, om = _before(c)
    Z, E = np.zeros((3, 3)), np.eye(3)
    # columns: U, u, OmegaC, I_L, tau_L
    A = np.block(
        [
            [M * E, Z, Z, -E, Z],  # M (U - V) = I_L
            [Z, m * E, Z, E, Z],  # m (u - v) = -I_L
            [Z, Z, I, -_skew(cL), -E],  # I (Ωc - Ω) = cL x I_L + τ_L
            [Z, Z, iM, _skew(cL - q), E],  # iM (Ωc - ω) = (cL - q) x (-I_L) - τ_L
            [-E, E, _skew(q), Z, Z],  # u - U - Ωc x q = 0
        ]
    )
    b = np.concatenate([M * V, m * v, I @ c["Omega_T"], iM @ om, np.zeros(3)])
    U, u, Oc, IL, tau = np.split(np.linalg.solve(A, b), 5)
    return {"U": U, "u": u, "OmegaC_T": Oc, "impulse": IL, "torque": tau, "iM": iM}


@pytest.mark.parametrize("seed", range(5))
def test_latch_matches_the_impulsive_linear_system(seed):
    case = _random_case(np.random.default_rng(seed))
    out, ref = _latch(case), _independent(case)
    for key in ("OmegaC_T", "impulse", "torque"):
        want = ref[key]
        np.testing.assert_allclose(
            out[key], want, rtol=0, atol=1e-10 * np.abs(want).max(), err_msg=key
        )
    np.testing.assert_allclose(out["U_T"], ref["U"], rtol=0, atol=1e-12 * np.abs(ref["U"]).max())
    V, v, om = _before(case)
    np.testing.assert_allclose(out["V_T"], V, rtol=0, atol=1e-12 * np.abs(V).max())
    # Energy: kinetic energy of both bodies before minus after.
    M, m, I, iM = case["M"], case["m"], case["I"], ref["iM"]
    Oc = ref["OmegaC_T"]

    def ke(mass, vel, inertia, w):
        return 0.5 * mass * vel @ vel + 0.5 * w @ inertia @ w

    loss = (
        ke(M, V, I, case["Omega_T"])
        + ke(m, v, iM, om)
        - ke(M, ref["U"], I, Oc)
        - ke(m, ref["u"], iM, Oc)
    )
    assert loss >= 0
    assert abs(out["energy_loss"] - loss) <= 1e-9 * max(abs(loss), 1e-12) + 1e-12 * ke(
        M, V, I, case["Omega_T"]
    )


@pytest.mark.parametrize("seed", range(5))
def test_momentum_is_conserved_across_the_latch(seed):
    case = _random_case(np.random.default_rng(10 + seed))
    out = _latch(case)
    M, m, I, q = case["M"], case["m"], case["I"], case["q_T"]
    iM = case["C_T"] @ case["i"] @ case["C_T"].T
    V, v, om = _before(case)
    Oc, R = out["OmegaC_T"], out["R_T"]
    r = R + q
    U = out["U_T"]
    u = case["VC_T"] + np.cross(Oc, r)  # m rides with the latched body
    # Linear momentum.
    np.testing.assert_allclose(
        M * U + m * u, M * V + m * v, rtol=0, atol=1e-12 * np.abs(M * V + m * v).max()
    )
    # Angular momentum about an inertial point: the CMC, and an arbitrary one.
    for origin in (np.zeros(3), np.array([3.0, -7.0, 2.0])):
        before = (
            I @ case["Omega_T"]
            + M * np.cross(R - origin, V)
            + iM @ om
            + m * np.cross(r - origin, v)
        )
        after = I @ Oc + M * np.cross(R - origin, U) + iM @ Oc + m * np.cross(r - origin, u)
        np.testing.assert_allclose(after, before, rtol=0, atol=1e-10 * np.abs(before).max())
    HcT = (
        I @ case["Omega_T"]
        + M * np.cross(R, V - case["VC_T"])
        + iM @ om
        + m * np.cross(r, v - case["VC_T"])
    )
    np.testing.assert_allclose(out["HcT"], HcT, rtol=0, atol=1e-11 * np.abs(HcT).max())
    # The impulse and torque on M are the change of M's own momenta (Eqs. 30, 32).
    P_L = -case["latch_point"]
    np.testing.assert_allclose(
        out["impulse"], M * (U - V), rtol=0, atol=1e-10 * M * np.abs(U).max()
    )
    np.testing.assert_allclose(
        I @ case["Omega_T"] + np.cross(out["impulse"], P_L) + out["torque"],
        I @ Oc,
        rtol=0,
        atol=1e-10 * np.abs(I @ Oc).max(),
    )


@pytest.mark.parametrize("seed", range(3))
def test_zero_relative_rates_give_zero_latch_loads(seed):
    case = _random_case(np.random.default_rng(20 + seed))
    case["qdot_rel_T"] = np.zeros(3)
    case["nu_T"] = np.zeros(3)
    out = _latch(case)
    M = case["M"]
    scale = M * np.abs(case["Omega_T"]).max() * np.abs(case["q_T"]).max()
    np.testing.assert_allclose(out["impulse"], 0, atol=1e-12 * scale)
    np.testing.assert_allclose(out["torque"], 0, atol=1e-12 * scale * np.abs(case["q_T"]).max())
    np.testing.assert_allclose(out["OmegaC_T"], case["Omega_T"], rtol=0, atol=1e-14)
    assert abs(out["energy_loss"]) < 1e-12 * scale


# --------------------------------------------------------------------------
# The public wrapper


def _vehicles(case):
    main = Vehicle(case["M"], case["I"], name="main")
    rdv = Vehicle(case["m"], case["i"], name="rendezvous")
    return main, rdv


def _kwargs(case):
    return dict(
        relative_attitude=case["C_T"],
        q=case["q_T"],
        qdot_rel=case["qdot_rel_T"],
        nu=case["nu_T"],
        Omega_T=case["Omega_T"],
        VC_T=case["VC_T"],
        latch_point=case["latch_point"],
    )


def test_wrapper_batches_like_single_cases():
    cases = [_random_case(np.random.default_rng(30 + k)) for k in range(4)]
    main, rdv = _vehicles(cases[0])
    kw = {k: np.stack([_kwargs(c)[k] for c in cases]) for k in _kwargs(cases[0])}
    # Same vehicles for every case: the per-case references use cases[0]'s bodies.
    batch = latch(main, rdv, **kw)
    for k, c in enumerate(cases):
        ref = _independent(
            {**c, "M": cases[0]["M"], "I": cases[0]["I"], "m": cases[0]["m"], "i": cases[0]["i"]}
        )
        np.testing.assert_allclose(batch.OmegaC_T[k], ref["OmegaC_T"], rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(
            batch.impulse[k], ref["impulse"], rtol=1e-9, atol=1e-10 * np.abs(ref["impulse"]).max()
        )
    d = batch.to_dict()
    assert set(d) == {
        "OmegaC_T",
        "V_T",
        "U_T",
        "R_T",
        "qdot_T",
        "impulse",
        "torque",
        "energy_loss",
        "HcT",
    }
    assert np.asarray(d["energy_loss"]).shape == (4,)


@pytest.mark.parametrize(
    ("field", "bad", "message"),
    [
        ("relative_attitude", np.diag([1.0, 1.0, -1.0]), "reflection"),
        ("relative_attitude", np.ones((3, 3)), "orthonormal"),
        ("q", [1.0, 2.0], "shape"),
        ("qdot_rel", [np.nan, 0.0, 0.0], "NaN"),
        ("nu", "fast", "expected"),
        ("Omega_T", [0.0, 0.0, np.inf], "NaN or inf"),
        ("VC_T", np.zeros((2, 3, 3)), "shape"),
        ("latch_point", [1.0, 2.0, 3.0, 4.0], "shape"),
    ],
)
def test_wrapper_rejects_bad_inputs_naming_the_field(field, bad, message):
    case = _random_case(np.random.default_rng(40))
    main, rdv = _vehicles(case)
    kw = {**_kwargs(case), field: bad}
    with pytest.raises(InputError, match=message) as err:
        latch(main, rdv, **kw)
    assert err.value.field == field


def test_wrapper_rejects_mismatched_batches_and_non_vehicles():
    case = _random_case(np.random.default_rng(41))
    main, rdv = _vehicles(case)
    kw = _kwargs(case)
    with pytest.raises(InputError) as err:
        latch(main, rdv, **{**kw, "q": np.zeros((2, 3)), "nu": np.zeros((3, 3))})
    assert err.value.field == "nu"
    with pytest.raises(InputError) as err:
        latch({"mass": 1.0}, rdv, **kw)
    assert err.value.field == "main"


def test_generated_signature_is_the_contract():
    """The runtime calls it by name and order (inputs fixed; outputs may grow)."""
    gen = load("latch")
    inputs = "M I m i C_T q_T qdot_rel_T nu_T Omega_T VC_T latch_point".split()
    assert [p[0] for p in gen.inputs] == inputs
    outputs = "OmegaC_T V_T U_T R_T qdot_T impulse torque energy_loss HcT".split()
    assert [p[0] for p in gen.outputs][:9] == outputs
