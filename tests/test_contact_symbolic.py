"""The contact phase, symbolically: the paper's printed results and the general forms.

The planar specialisations come from ``derive.examples`` (the same machinery
as the emitted 3-D functions, with the examples' data substituted); the
printed formulas are typed in here from the paper, with docs/notation.md's reading
notes (nu0 for the OCR's u0/y0, I_c and I the same impulse).
"""

import functools
import random

import pytest
import sympy as sp

from derive.closed_form import expand_blocks
from derive.contact import contact_prescribed, contact_torque_free
from derive.examples import EX1, EX2, example_1_contact, example_2_contact
from tests.conftest import SHARED_DERIVATION_GROUP

# On the worker of the session's derivation (tests/conftest.py): the paper's
# examples (derive.examples, functools-cached) are derived there for the
# LaTeX document already, so these tests read them instead of deriving again.
pytestmark = pytest.mark.xdist_group(SHARED_DERIVATION_GROUP)


@functools.cache
def general(model: str):
    """The registered 3-D closed form (derived once per test session)."""
    return contact_prescribed() if model == "prescribed" else contact_torque_free()


def zero(expr) -> bool:
    if isinstance(expr, sp.MatrixBase):
        return all(sp.simplify(e) == 0 for e in expr)
    return sp.simplify(expr) == 0


def results(fn) -> dict:
    out = {}
    for r in fn():
        assert (r.tag, r.name) not in out
        out[(r.tag, r.name)] = r.derived
    return out


# --------------------------------------------------------------------------
# Example 1


@functools.cache
def ex1():
    return results(example_1_contact)


def ex1_printed_Omega0():
    e = EX1
    return e.I * e.lambda_0 / (2 * (e.I + e.M * e.b**2))  # Eq. (37)


@pytest.mark.parametrize(
    "name, printed",
    [
        ("V1", lambda e, W: e.U_0 - e.b * W),
        ("V2", lambda e, W: -e.nu / 2),
        ("v1", lambda e, W: e.U_0 + e.b * W),
        ("v2", lambda e, W: e.nu / 2),
        ("Omega0", lambda e, W: W),
    ],
)
def test_example_1_eq_37(name, printed):
    assert zero(ex1()[("37", name)] - printed(EX1, ex1_printed_Omega0()))


def test_example_1_impulse_and_torque():
    e, W = EX1, ex1_printed_Omega0()
    impulse = sp.Matrix([-e.M * e.b * W, -e.M * e.nu / 2])
    torque = (e.I + e.M * e.b**2) * W + e.M * e.a * e.nu / 2
    assert zero(ex1()[("", "impulse")] - impulse)
    assert zero(ex1()[("", "torque")] - torque)


# --------------------------------------------------------------------------
# Example 2


@functools.cache
def ex2():
    return results(example_2_contact)


def ex2_printed():
    """Eq. (51b) and the definitions printed under it."""
    e = EX2
    eps = e.m / e.M
    d = e.delta_0
    I0c = e.I + e.i + e.m / (1 + eps) * (e.a**2 + e.b**2 + 2 * e.a * e.b * sp.cos(d))
    i0 = e.i + e.m / (1 + eps) * e.b * (e.a * sp.cos(d) + e.b)
    H0c = -e.m / (1 + eps) * (e.a * e.u_0 + e.b * e.U_0) * sp.sin(d)
    return {"eps": eps, "I0c": I0c, "i0": i0, "H0c": H0c, "Omega0": (i0 * e.mu_0 + H0c) / I0c}


def ex2_printed_51a():
    e, p = EX2, ex2_printed()
    eps, W, d, b, a = p["eps"], p["Omega0"], e.delta_0, e.b, e.a
    c, s = sp.cos(d), sp.sin(d)
    return {
        "V1": (e.U_0 + eps * e.u_0 * c - eps * b * (W - e.mu_0) * s) / (1 + eps),
        "V2": eps / (1 + eps) * (e.u_0 * s + a * W + b * (W - e.mu_0) * c),
        "v1": (e.U_0 + eps * e.u_0 * c + b * (W - e.mu_0) * s) / (1 + eps),
        "v2": (eps * e.u_0 * s - a * W - b * (W - e.mu_0) * c) / (1 + eps),
    }


@pytest.mark.parametrize("name", ["V1", "V2", "v1", "v2"])
def test_example_2_eq_51a(name):
    assert zero(ex2()[("51a", name)] - ex2_printed_51a()[name])


@pytest.mark.parametrize("name", ["I0c", "i0", "H0c", "Omega0"])
def test_example_2_eq_51b(name):
    assert zero(ex2()[("51b", name)] - ex2_printed()[name])


def test_example_2_eq_51b_as_printed():
    """I_0^c Omega0 = i_0 mu0 + H_0^c with the derived named intermediates."""
    r = ex2()
    assert zero(r[("51b", "I0c")] * r[("51b", "Omega0")] - r[("51b", "b0")])
    assert zero(r[("51b", "b0")] - r[("51b", "i0")] * EX2.mu_0 - r[("51b", "H0c")])


def test_example_2_impulse_and_torque():
    e, p, v = EX2, ex2_printed(), ex2_printed_51a()
    impulse = sp.Matrix([e.M * (v["V1"] - e.U_0), e.M * v["V2"]])
    torque = e.I * p["Omega0"] + e.M * v["V2"] * e.a
    assert zero(ex2()[("", "impulse")] - impulse)
    assert zero(ex2()[("", "torque")] - torque)


# --------------------------------------------------------------------------
# General 3-D forms


def test_cmc_inertia_is_the_named_J0():
    """J0 = I + C i C^T + mu_r(|q|^2 1 - q q^T), q = p - P, typed in from the inputs."""
    cf = general("prescribed")
    I, i, C = cf.input("I").value, cf.input("i").value, cf.input("C").value
    M, m = cf.input("M").value[0], cf.input("m").value[0]
    P = -cf.input("main_point").value
    p = -C * cf.input("rendezvous_point").value
    q = p - P
    expected = I + C * i * C.T + M * m / (M + m) * (q.dot(q) * sp.eye(3) - q * q.T)
    J0 = expand_blocks(cf.block("J0").symbols, cf.blocks)
    assert all(sp.expand(sp.cancel(e)) == 0 for e in J0 - expected)


def test_appendix_torque_is_identically_zero():
    """Eq. (10) for the torque-free closed form is zero for any impulse: with
    Omega0 from the chain, H0 - Sigma0 - I_c x P vanishes identically."""
    cf = general("torque-free")
    assert cf.output("torque").value == sp.zeros(3, 1)
    keep_free = [b for b in cf.blocks if b.name != "Ic"]  # the impulse stays a symbol
    I = cf.input("I").value
    Lambda0 = cf.input("Lambda0").value
    P = -cf.input("main_point").value
    Ic = cf.output("impulse").value
    Omega0 = expand_blocks(cf.output("Omega0").value, keep_free)
    assert Ic.free_symbols <= Omega0.free_symbols  # the impulse really is free
    torque = I * Omega0 - I * Lambda0 - Ic.cross(P)
    assert zero(torque)


def test_appendix_each_vehicle_keeps_its_angular_momentum_about_the_contact_point():
    """(2') and (4') hold for any impulse.  m's inertia in main axes stays the
    named i' = C i C^T (the identity holds for any symmetric i')."""
    cf = general("torque-free")
    keep_free = [b for b in cf.blocks if b.name not in ("Ic", "iM")]
    inp = {p.name: p.value for p in cf.inputs}
    iM = cf.block("iM").symbols
    P = -inp["main_point"]
    p = -expand_blocks(cf.block("rho_M").symbols, cf.blocks)
    M, m = inp["M"][0], inp["m"][0]
    out = {
        name: expand_blocks(cf.output(name).value, keep_free)
        for name in ("V0", "v0", "Omega0", "omega0")
    }
    main_change = inp["I"] * (out["Omega0"] - inp["Lambda0"]) + M * P.cross(out["V0"] - inp["U0"])
    rdv_change = iM * (out["omega0"] - inp["lambda0"]) + m * p.cross(out["v0"] - inp["u0"])
    for e in [*main_change, *rdv_change]:
        assert sp.cancel(sp.expand(e)) == 0


def _rational_point(cf, seed: int) -> dict:
    """Exact rational values for every input symbol (masses positive, inertias
    diagonally dominant so that every named matrix is invertible)."""
    rng = random.Random(seed)
    point = {}
    for port in cf.inputs:
        for j in range(port.value.rows):
            for k in range(port.value.cols):
                sym = port.value[j, k]
                if not isinstance(sym, sp.Symbol) or sym in point:
                    continue
                if port.name in ("M", "m"):
                    val = sp.Rational(rng.randint(1, 50), rng.randint(1, 9))
                elif port.name in ("I", "i"):
                    val = sp.Rational(rng.randint(40, 90) if j == k else rng.randint(-9, 9), 7)
                else:
                    val = sp.Rational(rng.randint(-30, 30), rng.randint(1, 11))
                point[sym] = val
    return point


@pytest.mark.parametrize("model", ["prescribed", "torque-free"])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_general_closed_form_solves_the_assembled_equations_exactly(model, seed):
    """The emitted chain, evaluated in exact rational arithmetic at a random
    point (any 3x3 C, not only rotations), satisfies every governing equation
    (1)-(4), or the appendix's, exactly; and the energy loss equals the drop in
    kinetic energy."""
    cf = general(model)
    values = _rational_point(cf, seed)
    for blk in cf.blocks:
        for sym, val in blk.pairs():
            values[sym] = val.xreplace(values)
    for eq in cf.equations:
        gap = (sp.Matrix(eq.lhs) - sp.Matrix(eq.rhs)).xreplace(values)
        assert gap == sp.zeros(*gap.shape), eq.tag
    iM = cf.block("iM").symbols
    out = {p.name: p.value.xreplace(values) for p in cf.outputs}
    inp = {p.name: p.value.xreplace(values) for p in cf.inputs}

    def ke(mass, inertia, v, w):
        return (mass * v.dot(v) + w.dot(inertia * w)) / 2

    before = ke(inp["M"][0], inp["I"], inp["U0"], inp["Lambda0"]) + ke(
        inp["m"][0], iM.xreplace(values), inp["u0"], inp["lambda0"]
    )
    after = ke(inp["M"][0], inp["I"], out["V0"], out["Omega0"]) + ke(
        inp["m"][0], iM.xreplace(values), out["v0"], out["omega0"]
    )
    assert out["energy_loss"][0] == before - after
