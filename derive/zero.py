"""An exact test that a rational function is identically zero.

``sympy.cancel(sympy.expand(e)) == 0`` decides it, but most of cancel's time
goes to what a zero test does not need: it expands the whole tree as sympy
expressions, then brings everything over one *least* common denominator
(polynomial gcds) and factors out common terms (``factor_terms``,
``gcd_terms``) to present the result.  Here the expression is read once,
bottom up, into sparse integer polynomials (``sympy.polys.rings``), each
sub-expression as ``num / (c * prod_k b_k**e_k)``: an integer ``c`` and a
multiset of *normalised* denominator polynomials ``b_k`` (primitive, positive
leading coefficient, no monomial factor, each variable of a monomial factor a
``b_k`` of its own).  A sum brings its terms over the product of the largest
power of each ``b_k`` that occurs, which is a common multiple but not
necessarily the least one: it takes no gcd at all.  Since every ``b_k`` is a
non-zero polynomial, ``e == 0`` if and only if its numerator is the zero
polynomial, which is exact integer arithmetic.

The variables are what cancel takes as independent: the symbols, every
function application (``sin(x)``, ...) and, for a rational power ``b**(p/q)``,
``b**(1/q)`` raised to ``p``.  Treating them as independent can only miss a
relation between them (``sqrt(x)**2 = x`` is applied by sympy when the
expression is built, not here), never invent one, so a True verdict is a
proof; a False verdict is confirmed by cancel, so that this test and cancel
always agree.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import sympy as sp
from sympy.core.exprtools import decompose_power
from sympy.polys.domains import ZZ
from sympy.polys.rings import PolyElement, PolyRing

#: A converted sub-expression: numerator, integer denominator, and the
#: exponents of the normalised denominator polynomials (keys of ``_Reader.base``).
_Value = tuple[PolyElement, int, dict[PolyElement, int]]


class _Unsupported(Exception):
    """A number that is not rational (floating point, imaginary): cancel decides."""


def _variables(exprs: Iterable[sp.Expr]) -> list[sp.Expr]:
    """The polynomial variables of ``exprs`` (see the module docstring), sorted."""
    found: set[sp.Expr] = set()
    seen: set[sp.Expr] = set()
    stack = list(exprs)
    while stack:
        e = stack.pop()
        if e in seen:
            continue
        seen.add(e)
        if e.is_Rational:
            continue
        if e.is_Number or e is sp.I or e in (sp.zoo, sp.nan, sp.oo, -sp.oo):
            raise _Unsupported
        if e.is_Add or e.is_Mul:
            stack.extend(e.args)
        elif e.is_Pow and e.exp.is_Rational:
            if not e.exp.is_Integer:
                found.add(decompose_power(e)[0])
            # A root's radicand too: zero_modulo reads it for the root's relation.
            stack.append(e.base)
        elif e.is_Pow:
            found.add(decompose_power(e)[0])
        else:
            found.add(e)
            if isinstance(e, sp.Abs):  # its argument too, for the relation |x|**2 = x**2
                stack.append(e.args[0])
    return sorted(found, key=sp.default_sort_key)


class _Reader:
    """Converts sympy expressions over one ring, memoised per node (the
    derivations' expressions share sub-trees)."""

    def __init__(self, gens: list[sp.Expr]) -> None:
        self.ring = PolyRing(gens, ZZ, "lex") if gens else PolyRing([sp.Dummy("one")], ZZ, "lex")
        self.index = {g: i for i, g in enumerate(gens)}
        self.memo: dict[sp.Expr, _Value] = {}
        #: Powers of each denominator polynomial already computed.
        self.powers: dict[tuple[PolyElement, int], PolyElement] = {}

    def power(self, b: PolyElement, k: int) -> PolyElement:
        if k == 1:
            return b
        key = (b, k)
        p = self.powers.get(key)
        if p is None:
            p = self.powers[key] = b**k
        return p

    def value(self, e: sp.Expr) -> _Value:
        v = self.memo.get(e)
        if v is None:
            v = self.memo[e] = self._value(e)
        return v

    def _value(self, e: sp.Expr) -> _Value:
        R = self.ring
        if e.is_Rational:
            return R(int(e.p)), int(e.q), {}
        if e.is_Add:
            return self._add([self.value(a) for a in e.args])
        if e.is_Mul:
            num, c, den = R.one, 1, {}
            for a in e.args:
                n, ca, da = self.value(a)
                num, c = num * n, c * ca
                for b, k in da.items():
                    den[b] = den.get(b, 0) + k
            return num, c, den
        if e.is_Pow and e.exp.is_Integer:
            k = int(e.exp)
            n, c, den = self.value(e.base)
            if k >= 0:
                return n**k, c**k, {b: x * k for b, x in den.items()}
            return self._inverse(n, c, den, -k)
        if e.is_Pow:
            g, k = decompose_power(e)
            return self._variable_power(g, int(k))
        return self._variable_power(e, 1)

    def _variable_power(self, g: sp.Expr, k: int) -> _Value:
        x = self.ring.gens[self.index[g]]
        if k >= 0:
            return x**k, 1, {}
        return self.ring.one, 1, {x: -k}

    def _inverse(self, n: PolyElement, c: int, den: dict[PolyElement, int], k: int) -> _Value:
        """``(n / (c * den))**-k``: den moves up; n is split into its integer
        content, its monomial factor (one variable at a time) and a primitive
        rest with a positive leading coefficient, so that equal factors
        reached by different routes are one key."""
        if not n:
            raise ZeroDivisionError("division by an expression that is identically zero")
        R = self.ring
        num = R(c**k)
        for b, x in den.items():
            num *= self.power(b, x * k)
        content, rest = n.primitive()
        if rest.LC < 0:
            content, rest = -content, -rest
        monom = tuple(map(min, zip(*rest.itermonoms(), strict=True)))
        if any(monom):
            rest = rest.quo_term((monom, ZZ.one))
        out: dict[PolyElement, int] = {}
        for i, a in enumerate(monom):
            if a:
                out[R.gens[i]] = a * k
        if rest != R.one:
            out[rest] = out.get(rest, 0) + k
        content = int(content) ** k
        if content < 0:
            num, content = -num, -content
        return num, content, out

    def _add(self, terms: list[_Value]) -> _Value:
        R = self.ring
        c = math.lcm(*(t[1] for t in terms))
        den: dict[PolyElement, int] = {}
        for _, _, d in terms:
            for b, k in d.items():
                if k > den.get(b, 0):
                    den[b] = k
        # Terms with the same denominator share one multiplication by the
        # factors they lack.
        groups: dict[frozenset, PolyElement] = {}
        for n, ct, d in terms:
            key = frozenset(d.items())
            scaled = n * (c // ct) if c != ct else n
            groups[key] = groups[key] + scaled if key in groups else scaled
        num = R.zero
        for key, n in groups.items():
            if not n:
                continue
            have = dict(key)
            for b, k in den.items():
                lack = k - have.get(b, 0)
                if lack:
                    n = n * self.power(b, lack)
            num += n
        return num, c, den


def polynomial_zero(exprs: Iterable[sp.Expr]) -> bool | None:
    """The gcd-free verdict alone: whether every expression's numerator, read
    with its variables independent (see the module docstring), is the zero
    polynomial; None for a number the integer reading does not take (a
    float, the imaginary unit)."""
    exprs = [sp.sympify(e) for e in exprs]
    try:
        reader = _Reader(_variables(exprs))
        return all(not reader.value(e)[0] for e in exprs)
    except _Unsupported:
        return None


def all_zero(exprs: Iterable[sp.Expr]) -> bool:
    """Whether every expression is identically zero as a rational function
    (the verdict of ``sympy.cancel(sympy.expand(e)) == 0``, decided exactly
    without gcds; see the module docstring)."""
    exprs = [sp.sympify(e) for e in exprs]
    if polynomial_zero(exprs):
        return True
    # Not zero as a polynomial identity in independent variables (or a number
    # the integer reading does not take): cancel has the last word, so the
    # verdict is always cancel's.  (Only a failing proof gets here.)
    return all(sp.cancel(sp.expand(e)) == 0 for e in exprs)


def is_zero(expr: sp.Expr) -> bool:
    """Whether ``expr`` is identically zero as a rational function (see :func:`all_zero`)."""
    return all_zero([expr])


def zero_modulo(exprs: Iterable[sp.Expr], relations: Iterable[sp.Expr]) -> bool:
    """Whether every expression vanishes wherever every relation does
    (``relations``: polynomials, e.g. ``|q|**2 - 1`` for a unit quaternion),
    and every root ``b**(1/q)`` among the variables is a ``q``-th root of ``b``.

    Exact: the numerator of each expression, read as in :func:`all_zero`, is
    reduced to its normal form modulo a Gröbner basis of the relations (lex
    order); a zero normal form means the numerator lies in the ideal they
    generate, so it vanishes wherever they do.  A denominator that lies in
    the ideal (undefined wherever the relations hold) is an error.  False
    means the numerator is not in the ideal: for relations such as unit
    norms, whose ideal holds every polynomial vanishing on their real points,
    the expression is then not zero there.
    """
    from sympy.polys.groebnertools import groebner

    exprs = [sp.sympify(e) for e in exprs]
    relations = [sp.sympify(r) for r in relations]
    try:
        reader = _Reader(_variables([*exprs, *relations]))
    except _Unsupported:
        raise ValueError("zero_modulo takes rational numbers only (no floats, no I)") from None
    basis = []
    for r in relations:
        num, _, den = reader.value(r)
        if den:
            raise ValueError(f"relation {r} is not a polynomial")
        basis.append(num)
    R = reader.ring
    for g, x in reader.index.items():
        # A root r = b**(1/q) is a variable with its relation r**q = b, which
        # every branch of the root satisfies.
        if g.is_Pow and g.exp.is_Rational and not g.exp.is_Integer and g.exp.p == 1:
            num, c, den = reader.value(g.base)
            lhs = R.gens[x] ** int(g.exp.q) * c
            for b, k in den.items():
                lhs *= b**k
            basis.append(lhs - num)
        elif isinstance(g, sp.Abs) and g.args[0].is_extended_real:
            # |x|**2 = x**2 for a real x.
            num, c, den = reader.value(g.args[0] ** 2)
            lhs = R.gens[x] ** 2 * c
            for b, k in den.items():
                lhs *= b**k
            basis.append(lhs - num)
    basis = groebner(basis, reader.ring)
    if basis == [reader.ring.one]:
        raise ValueError("the relations have no common zero")
    for e in exprs:
        num, _, den = reader.value(e)
        for b in den:
            if not b.rem(basis):
                raise ZeroDivisionError(f"a denominator of {e} vanishes wherever the relations do")
        if num.rem(basis):
            return False
    return True
