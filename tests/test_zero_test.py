"""derive.zero: the exact zero tests the derivations' proofs use.

``all_zero`` must give the verdict of ``sympy.cancel(sympy.expand(e)) == 0``
(what ``derive.closed_form.same`` used before) on rational functions that are
zero only once brought over a common denominator, and on the same functions
perturbed; ``zero_modulo`` must prove identities that hold only on a set
(unit quaternions, a root's square, |x|^2 = x^2) and reject perturbed ones.
"""

from __future__ import annotations

import random

import pytest
import sympy as sp

from derive.kinematics import quat_dcm
from derive.zero import all_zero, is_zero, polynomial_zero, zero_modulo

X = sp.symbols("x y z w", real=True)


def poly(rng: random.Random, degree: int = 2, terms: int = 3) -> sp.Expr:
    """A random non-zero polynomial in X with small integer coefficients (kept
    small: the reference verdict, cancel, is what these tests spend)."""
    out = sp.Integer(0)
    while out == 0:
        out = sum(
            rng.randint(-5, 5) * sp.Mul(*(rng.choice(X) for _ in range(rng.randint(0, degree))))
            for _ in range(terms)
        )
    return out


def nonconstant(rng: random.Random) -> sp.Expr:
    while True:
        p = poly(rng)
        if p.free_symbols:
            return p


def rearrangements(rng: random.Random) -> list[sp.Expr]:
    """Rational functions that are identically zero, none of them zero as
    written (sympy does not cancel them on construction)."""
    f, g, h1, h2, h3 = poly(rng), poly(rng), *(nonconstant(rng) for _ in range(3))
    num = sp.expand(f * g)
    parts = sp.Add.make_args(num)
    cut = rng.randint(0, len(parts))
    out = [
        # f g / h against its numerator split and expanded
        f * g / h1 - sp.Add(*parts[:cut]) / h1 - sp.Add(*parts[cut:]) / h1,
        # distinct denominators sharing factors, against one common denominator
        f / (h1 * h2) + g / (h2 * h3) - (f * h3 + g * h1) / (h1 * h2 * h3),
        # powers of shared factors, the denominator expanded on one side
        f / h1**2 - f * h2**2 / sp.expand(h1**2 * h2**2) + g / (h1 * h2) - g * h1 / (h1**2 * h2),
        # a rational number times the terms, with the sign moved into a denominator
        sp.Rational(3, 7) * f / (h1 - h2) + sp.Rational(3, 7) * f / (h2 - h1),
    ]
    # partial fractions in one variable recombined
    x = X[0]
    den = sp.expand((x - rng.randint(1, 4)) * (x + rng.randint(1, 4)) ** 2 * (x**2 + 1))
    top = sp.expand(sum(rng.randint(-3, 3) * x**k for k in range(4)) + 1)
    out.append(sp.apart(top / den, x) - top / den)
    return out


#: (A rearrangement that sympy already evaluates to 0 as built is left out.)
CASES = [e for seed in range(6) for e in rearrangements(random.Random(seed)) if e != 0]


@pytest.mark.parametrize("k", range(len(CASES)))
def test_identities_are_zero_as_cancel_says(k):
    e = CASES[k]
    assert e != 0  # not already zero as built
    assert sp.cancel(sp.expand(e)) == 0
    assert is_zero(e)


@pytest.mark.parametrize("k", range(len(CASES)))
def test_perturbed_identities_are_not_zero(k):
    """Each case is 0 (the test above), so each perturbed one is the
    perturbation, not 0; the gcd-free reading must say so by itself."""
    rng = random.Random(100 + k)
    e = CASES[k]
    den = [a.base for a in sp.preorder_traversal(e) if a.is_Pow and a.exp.is_negative]
    small = sp.Rational(1, 10**9) * rng.choice(X) / (rng.choice(den) if den else 1)
    for wrong in (e + small, e + sp.Rational(1, 10**12), e * X[1] + X[2] / (X[3] ** 2 + 1)):
        assert polynomial_zero([wrong]) is False


@pytest.mark.parametrize("k", range(0, len(CASES), 4))
def test_a_perturbed_identity_is_not_zero_for_cancel_either(k):
    wrong = CASES[k] + X[k % 4] / (X[(k + 1) % 4] ** 2 + 1)
    assert (sp.cancel(sp.expand(wrong)) == 0) is False
    assert all_zero([wrong]) is False


def test_the_polynomial_reading_decides_identities_without_cancel(monkeypatch):
    """The identities are proven by the gcd-free reading alone (cancel is
    there only to confirm a 'not zero')."""

    def refuse(*args, **kwargs):
        raise AssertionError("cancel was called")

    monkeypatch.setattr(sp, "cancel", refuse)
    assert all_zero(CASES)


def test_a_matrix_with_one_non_zero_entry_is_not_zero():
    assert polynomial_zero([*CASES[:5], CASES[5] + X[0]]) is False


def test_functions_and_roots_are_independent_variables_as_in_cancel():
    x, y = X[:2]
    assert is_zero(
        sp.sin(x) / (sp.cos(y) + 1) - sp.sin(x) * sp.cos(y) / (sp.cos(y) ** 2 + sp.cos(y))
    )
    assert is_zero(sp.sqrt(x + y) ** 3 / (x + y) - sp.sqrt(x + y))
    # sin^2 + cos^2 = 1 is not a rational-function identity: cancel says no as well
    assert is_zero(sp.sin(x) ** 2 + sp.cos(x) ** 2 - 1) is False


def test_floats_and_imaginary_numbers_fall_back_to_cancel():
    x = X[0]
    assert polynomial_zero([sp.Float(0.5) * x]) is None
    assert polynomial_zero([sp.I * x]) is None
    assert is_zero(sp.Float(0.5) * x / (x + 1) - x / (2 * x + 2))
    assert is_zero(sp.I * x / (x + 1) - sp.I * x**2 / (x**2 + x))
    assert is_zero(sp.Float(0.5) * x - x / 3) is False


def test_a_denominator_identically_zero_is_an_error():
    x, y = X[:2]
    vanishing = sp.Add(sp.expand((x + y) ** 2), -(x**2) - 2 * x * y, -(y**2), evaluate=False)
    assert vanishing != 0
    with pytest.raises(ZeroDivisionError):
        all_zero([1 / sp.Pow(vanishing, 1, evaluate=False) + x])


# --------------------------------------------------------------------------
# zero_modulo: identities on a set


def test_a_unit_quaternion_dcm_is_orthogonal_only_on_unit_quaternions():
    q = sp.Matrix(sp.symbols("q_1:5", real=True))
    C = quat_dcm(q)
    gap = C.T * C - sp.eye(3)
    assert zero_modulo(gap, [q.dot(q) - 1])
    assert not zero_modulo(gap, [])
    assert not all_zero(gap)
    assert not zero_modulo(gap + sp.diag(sp.Rational(1, 10**6), 0, 0), [q.dot(q) - 1])
    # det C = 1 too, and a rotation keeps cross products: C^T (a x b) = C^T a x C^T b
    assert zero_modulo([C.det() - 1], [q.dot(q) - 1])
    a, b = sp.Matrix(sp.symbols("a_1:4", real=True)), sp.Matrix(sp.symbols("b_1:4", real=True))
    assert zero_modulo(C.T * a.cross(b) - (C.T * a).cross(C.T * b), [q.dot(q) - 1])


def test_roots_and_absolute_values_carry_their_relations():
    x, y = X[:2]
    b = sp.Symbol("beta", positive=True)
    assert zero_modulo([1 / (sp.sqrt(b) + 1) - (sp.sqrt(b) - 1) / (b - 1)], [])
    assert not zero_modulo([1 / (sp.sqrt(b) + 1) - (sp.sqrt(b) + 1) / (b - 1)], [])
    r = sp.cbrt(x**2 + y)
    assert zero_modulo([r**3 / (x**2 + y) - 1, r**4 - (x**2 + y) * r], [])
    assert zero_modulo([sp.Abs(x) ** 2 * y - x**2 * y], [])
    assert zero_modulo([sp.Abs(x) ** 3 - x**2 * sp.Abs(x)], [])
    # |z|^2 = z^2 only for a real z
    z = sp.Symbol("zc")
    assert not zero_modulo([sp.Abs(z) ** 2 - z**2], [])
    s = sp.Symbol("sigma", real=True)
    assert zero_modulo([s**3 * x - s * x, s**2 / (s * x + 1) - 1 / (s * x + 1)], [s**2 - 1])
    assert not zero_modulo([s**3 * x - x], [s**2 - 1])


def test_zero_modulo_refuses_a_denominator_that_vanishes_on_the_set():
    x, y = X[:2]
    with pytest.raises(ZeroDivisionError, match="denominator"):
        zero_modulo([y / (x**2 + y**2 - 1)], [x**2 + y**2 - 1])
    with pytest.raises(ValueError, match="no common zero"):
        zero_modulo([x], [x, x - 1])
    with pytest.raises(ValueError, match="not a polynomial"):
        zero_modulo([x], [1 / x - 1])
    with pytest.raises(ValueError, match="rational numbers only"):
        zero_modulo([sp.Float(0.5) * x], [])
