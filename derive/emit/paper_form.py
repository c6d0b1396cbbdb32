"""Paper-form heuristics: the planar Examples 1 and 2 printed as the paper prints them.

``examples.tex`` prints the planar specialisations of the paper's Examples 1
and 2 (``derive.examples``) in the paper's form: a contact result is written
through Omega_0 from the contact chain, m and M through epsilon with the
paper's ``(1+epsilon)^{-1}``, named quantities of the example (H_0^c, I_0^c,
I_T^c, ...) are recognised as factors and divisors, and the paper's relations
(Eqs. 40, 51b, 53, 58, 59) are stated between them.  Every candidate
arrangement is an exact rewriting; the one printed (the narrowest, see
:func:`_score`) is checked equal to the derived expression before it is
written.  The attitude changes theta_T (Eqs. 43, 56), integrals over the
maneuver, print in the paper's arctangent form (:data:`INTEGRAL_FORMS`),
certified equal to the derived integral by :func:`equal_by_derivative`; r_g
and I_1, square roots, print as their squares.
"""

from __future__ import annotations

import functools
import importlib
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import sympy as sp

from derive.closed_form import expand_blocks
from derive.emit.layout import (
    HEADER,
    PHASE_TITLES,
    Display,
    Exported,
    Fragment,
    Row,
    Writer,
    tex_width,
    tokens,
)
from derive.emit.parallel import Forked, forked_map, jobs
from derive.emit.printer import (
    Bracket,
    DockingLatexPrinter,
    Inverse,
    Juxtapose,
    Paren,
    Terms,
    describe,
    escape_text,
    fallback_latex,
    plain,
    sentence,
)
from derive.emit.roundtrip import cache_dir, require_round_trip

# --------------------------------------------------------------------------
# Examples (planar specialisations in the paper's form)

#: Functions of derive.examples whose results the examples fragment prints.
EXAMPLE_SOURCES: tuple[tuple[str, str], ...] = (
    ("example_1_contact", "Example 1, initial contact"),
    ("example_1_maneuver", "Example 1, continuous maneuver"),
    ("example_1_latch", "Example 1, latching"),
    ("example_2_contact", "Example 2, initial contact"),
    ("example_2_maneuver", "Example 2, continuous maneuver"),
    ("example_2_latch", "Example 2, latching"),
)


@functools.cache
def example_results() -> tuple[tuple[str, str, tuple], ...]:
    """(function, title, results) for every example function derive.examples defines."""
    try:
        mod = importlib.import_module("derive.examples")
    except ModuleNotFoundError as exc:
        if exc.name != "derive.examples":
            raise
        return ()
    out = []
    for fn_name, title in EXAMPLE_SOURCES:
        fn: Callable | None = getattr(mod, fn_name, None)
        if fn is not None:
            out.append((fn_name, title, tuple(fn())))
    return tuple(out)


def equal(a, b) -> bool:
    """Exact equality of rational functions of symbols and of sines and
    cosines (reduced with sin^2 + cos^2 = 1); sympy's simplify otherwise."""
    d = sp.sympify(plain(a) - plain(b))
    if isinstance(d, sp.MatrixBase):
        return all(equal(x, 0) for x in d)
    d = sp.expand(d)
    if d == 0:
        return True
    trig = sorted(d.atoms(sp.sin, sp.cos), key=sp.default_sort_key)
    args = sorted({f.args[0] for f in trig}, key=sp.default_sort_key)
    others = [f for f in d.atoms(sp.Function) if not isinstance(f, (sp.sin, sp.cos))]
    if not others:
        sub, pairs = {}, []
        for n, x in enumerate(args):
            S, C = sp.Dummy(f"s{n}"), sp.Dummy(f"c{n}")
            sub[sp.sin(x)], sub[sp.cos(x)] = S, C
            pairs.append((S, C))
        num = sp.expand(sp.numer(sp.together(d.xreplace(sub))))
        for S, C in pairs:
            num = sp.rem(num, S**2 + C**2 - 1, S)
        if sp.expand(num) == 0:
            return True
    return sp.simplify(d) == 0


#: How the paper names the examples' results (derive.examples names them in
#: code); (phase, name) entries override the plain name.
PAPER_NAMES: dict[str | tuple[str, str], str] = {
    "V1": "V_1", "V2": "V_2", "v1": "v_1", "v2": "v_2", "Omega0": r"\Omega_0",
    "I0c": r"I_0^{\mathrm{c}}", "i0": "i_0", "H0c": r"H_0^{\mathrm{c}}", "b0": "b_0",
    "Omega": r"\Omega", "hc": r"h^{\mathrm{c}}", "Ic": r"I^{\mathrm{c}}", "i_t": "i(t)",
    "torque_c": r"N^{\mathrm{c}}", "OmegaC_T": r"\Omega_T^{\mathrm{c}}", "Omega_T": r"\Omega_T",
    "qdot_T": r"\dot{\mathbf{q}}_T", "R_T": r"\mathbf{R}_T", "I_Tc": r"I_T^{\mathrm{c}}",
    "i_T": "i_T", "theta_T": r"\theta_T", "r_g": "r_g", "I_1": "I_1", "I_2": "I_2",
    ("contact", "impulse"): r"\mathbf{I}_c", ("contact", "torque"): r"\tau_c",
    ("latch", "impulse"): r"\mathbf{I}_L", ("latch", "torque"): r"\tau_L",
}  # fmt: skip

#: Results of the contact examples that are outputs of the planar contact
#: closed form: (port, components) -- written through Omega_0 as the paper does.
CONTACT_OUTPUTS = {
    "V1": ("V0", [0]), "V2": ("V0", [1]), "v1": ("v0", [0]), "v2": ("v0", [1]),
    "impulse": ("impulse", [0, 1]), "torque": ("torque", [2]),
}  # fmt: skip

#: The paper's relations between named results: tag -> (left factors, right
#: terms or None for "the value of the left side").  Shown when every name is
#: a result (or scalar) of the example, checked with the derived values; the
#: left side's unknown (its last factor) is then not printed on its own.
RELATIONS: dict[str, tuple[tuple[str, ...], tuple[tuple[str, ...], ...] | None]] = {
    "40": (("Omega", "Ic"), None),  # Omega [2I + (M/2)(2b - nu t)^2] = H0c = I lambda_0
    "51b": (("I0c", "Omega0"), (("i0", "mu_0"), ("H0c",))),
    "53": (("Ic", "Omega"), (("i_t", "mu_0"), ("H0c",))),
    "59": (("I_Tc", "Omega_T"), (("i_T", "mu_0"), ("H0c",))),
}
#: Code names in derive.examples' descriptions, typeset in prose.
EXAMPLE_WORDS = {
    "Omega0": r"\Omega_0", "omega0": r"\omega_0", "mu0": r"\mu_0", "H0c": r"H_0^{\mathrm{c}}",
    "I0c": r"I_0^{\mathrm{c}}", "i0": "i_0", "b0": "b_0", "Omega": r"\Omega",
    "Omega_dot": r"\dot{\Omega}", "delta": r"\delta", "J0": r"\mathbf{I}_0^{\mathrm{c}}",
    "Ic": r"I^{\mathrm{c}}", "pi": r"\pi",
}  # fmt: skip

#: Results that only restate a relation's right-hand side.
RELATION_RHS = {"b0", "b"}
RELATION_RHS_LABELS = {"b_0", "b"}


@dataclass
class PaperContext:
    """The named quantities of one example (1 or 2), across its phases: each
    result's paper symbol and derived value, for recognising them in later
    results (I_T^c in the latch impulse, H_0^c in Omega_T^c, ...)."""

    symbols: dict[str, sp.Symbol] = field(default_factory=dict)
    values: dict[sp.Symbol, sp.Expr] = field(default_factory=dict)
    #: Per context (the examples: "1", "2"), the names and values its rows use.
    contexts: dict[str, tuple[dict, dict]] = field(default_factory=dict)

    def scope(self, row: Exported) -> tuple[dict, dict]:
        """(names, values) for reading ``row`` back."""
        return self.contexts.get(row.context, (self.names, self.values))

    names: dict[sp.Symbol, str] = field(default_factory=dict)
    scalars: dict[str, sp.Symbol] = field(default_factory=dict)
    eps: sp.Symbol | None = None
    nu0: sp.Expr = sp.Integer(0)
    #: Names never offered for recognition in other results (the attitude
    #: change theta_T and the abbreviations printed with it).
    private: set[str] = field(default_factory=set)

    def add(self, name: str, value: sp.Expr, latex: str, sym: sp.Symbol | None = None) -> None:
        sym = sym or sp.Symbol(f"paper_{name}", real=True)
        self.symbols[name] = sym
        self.values[sym] = value
        self.names[sym] = latex
        for s in sp.sympify(value).free_symbols:
            self.scalars.setdefault(s.name, s)

    def pool(self, before: str | None = None, exclude=()) -> list[tuple[sp.Symbol, sp.Expr]]:
        """Named quantities worth recognising (neither a symbol nor a number),
        defined before the result ``before``."""
        out = []
        for name, s in self.symbols.items():
            if name == before:
                break
            v = self.values[s]
            if name in exclude or name in self.private:
                continue
            if not v.is_Symbol and not v.is_number:
                out.append((s, v))
        return out


def _spec_for(fn_name: str):
    try:
        mod = importlib.import_module("derive.examples")
    except ModuleNotFoundError:
        return None
    form = getattr(mod, f"{fn_name}_form", None)
    return form() if callable(form) else None


def _chain_value(spec, port: str, k: int, keep: set[str]) -> sp.Expr:
    """A contact output with the example data in, the kept blocks unexpanded."""
    blocks = [b for b in spec.blocks if b.name not in keep]
    value = spec.form.output(port).value[k]
    return sp.factor_terms(sp.cancel(expand_blocks(value.xreplace(dict(spec.data)), blocks)))


def _group_relative(expr: sp.Expr, omega: sp.Symbol, nu: sp.Expr) -> sp.Expr:
    """Write ``c_O Omega + c_s s`` through ``omega = Omega + nu`` (nu = c s), the
    paper's ``b(Omega_0 - mu_0)``."""
    if not isinstance(nu, sp.Expr) or nu == 0:
        return expr
    c, syms = nu.as_coeff_mul()
    if len(syms) != 1 or not syms[0].is_Symbol:
        return expr
    s = syms[0]
    poly = sp.expand(expr)
    c_s, c_o = poly.coeff(s, 1), poly.coeff(omega, 1)
    if c_s == 0 or c_o == 0 or c_s.has(s, omega) or c_o.has(s, omega):
        return expr
    k = sp.factor_terms(c_s / c)
    rest = sp.expand(poly - c_s * s - c_o * omega)
    return rest + sp.factor_terms(sp.expand(c_o - k)) * omega + k * Paren(omega + nu)


def _inner(expr: sp.Expr, ctx: PaperContext) -> sp.Expr:
    """A bracketed sum, with Omega_0 - mu_0 grouped where the example has it."""
    expr = sp.expand(expr)
    om = ctx.symbols.get("Omega0")
    if om is not None and expr.has(om):
        expr = _group_relative(expr, om, ctx.nu0)
    return expr


def _split_content(expr: sp.Expr) -> tuple[sp.Expr, list[sp.Expr]]:
    """``c * (sum) * (sum)``: the monomial content and the sums."""
    t = sp.factor_terms(expr)
    if t.is_Add:
        return sp.Integer(1), [t]
    content = [f for f in sp.Mul.make_args(t) if not f.is_Add]
    sums = [f for f in sp.Mul.make_args(t) if f.is_Add]
    return sp.Mul(*content), sums


def _over_one_plus_eps(g: sp.Expr, e: sp.Symbol, ctx: PaperContext) -> list[sp.Expr]:
    """Forms of ``g`` with the paper's (1+epsilon)^{-1}: a prefactor before a
    bracket, or partial fractions in epsilon."""
    one_e = 1 + e
    forms: list[sp.Expr] = []
    num, den = sp.fraction(sp.cancel(sp.together(g)))
    if den.has(e):
        q, r = sp.div(sp.Poly(den, e), sp.Poly(one_e, e))
        if r.is_zero and not q.as_expr().has(e):
            content, sums = _split_content(num)
            front = content / q.as_expr()
            if sums:
                inner = _inner(sp.Mul(*sums), ctx)
                forms.append(_juxt(front, [Inverse(one_e), inner]))
    if g.has(e):
        try:
            parts = sp.apart(sp.cancel(g), e)
        except (sp.PolynomialError, NotImplementedError):
            parts = None
        if parts is not None:
            terms = []
            for t in sp.Add.make_args(parts):
                n, d = sp.fraction(sp.factor(t))
                if sp.expand(d - one_e) == 0:
                    content, sums = _split_content(n)
                    terms.append(_juxt(content, [Inverse(one_e), *[_inner(x, ctx) for x in sums]]))
                else:
                    terms.append(t)
            forms.append(sp.Add(*terms, evaluate=False) if len(terms) > 1 else terms[0])
    return forms


def _juxt(front: sp.Expr, body: list[sp.Expr]) -> sp.Expr:
    r"""``front`` (a monomial, maybe a fraction) followed by ``body`` factors;
    sines and cosines go last, as the paper writes ``b(a + b) \sin\delta_0``."""
    if front.could_extract_minus_sign():
        return -_juxt(-front, body)
    funcs = [f for f in sp.Mul.make_args(front) if isinstance(f, sp.Function)]
    front = sp.Mul(*[f for f in sp.Mul.make_args(front) if not isinstance(f, sp.Function)])
    body = [_group(b) for b in body]
    return Juxtapose(*([front] if front != 1 else []), *body, *funcs)


def _group(x: sp.Expr) -> sp.Expr:
    """A sum as a factor: in brackets when it holds parentheses, else in them."""
    if not sp.sympify(x).is_Add:
        return x
    return (
        Bracket(x)
        if x.has(Paren) or any(a.is_Add for t in x.args for a in sp.Mul.make_args(t))
        else Paren(x)
    )


def _arrangements(g: sp.Expr, ctx: PaperContext) -> list[sp.Expr]:
    """Candidate paper forms of ``g``, each exactly equal to it."""
    if _complexity(g) > BIG:
        # A long expression is only worth re-arranging through epsilon below
        # (the paper never prints one); factor and collect would cost seconds.
        out = [g]
    else:
        out = [g, sp.factor(g)]
    masses = [ctx.scalars[n] for n in ("M", "m", "I", "i") if n in ctx.scalars]
    expanded = sp.expand(g) if _complexity(g) <= BIG else g
    if expanded.is_Add:
        out.append(sp.collect(expanded, [x for x in masses if g.has(x)], sp.factor))
        states = [x for x in g.free_symbols if x.name in ("theta", "thetadot", "zOmega0")]
        if states:
            out.append(sp.collect(expanded, sorted(states, key=str), sp.factor))
    content, sums = _split_content(sp.cancel(g))
    if sums and content != 1:
        inner = sp.Mul(*sums)
        for arr in (
            inner,
            sp.collect(sp.expand(inner), [x for x in masses if inner.has(x)], sp.factor),
        ):
            out.append(_juxt(content, [arr]))
    M, m, e = ctx.scalars.get("M"), ctx.scalars.get("m"), ctx.eps
    if e is not None and M is not None and m is not None and g.has(M, m):
        for ge in (sp.cancel(g.xreplace({m: e * M})), sp.cancel(g.xreplace({M: m / e}))):
            out += _over_one_plus_eps(ge, e, ctx)
            c, ss = _split_content(ge)
            c0 = sp.Mul(*[x for x in sp.Mul.make_args(c) if not x.has(e)])
            if ss and c0 != 1:
                for arr in _over_one_plus_eps(sp.cancel(ge / c0), e, ctx):
                    out.append(_juxt(c0, [Bracket(arr) if plain(arr).is_Add else arr]))
    return out


def _probe(expr: sp.Expr) -> complex | None:
    """``expr`` at a fixed generic point (a cheap inequality test)."""
    point = {
        s: sp.Rational(3 + (7 * n) % 11, 5 + (3 * n) % 7)
        for n, s in enumerate(sorted(expr.free_symbols, key=str))
    }
    try:
        return complex(sp.N(expr.xreplace(point), 20))
    except (TypeError, ValueError, ZeroDivisionError):
        return None


def _maybe_equal(a: sp.Expr, b: sp.Expr) -> bool:
    pa, pb = _probe(a - b), 0
    return pa is None or abs(pa - pb) < 1e-9


def _complexity(expr) -> int:
    try:
        return _str_length(expr)
    except TypeError:  # a mutable matrix
        return len(str(expr))


@functools.lru_cache(maxsize=4096)
def _str_length(expr) -> int:
    return len(str(expr))


@functools.lru_cache(maxsize=1024)
def _num_is_add(q: sp.Expr) -> bool:
    """The numerator of ``q``, brought to one fraction, is a sum."""
    return sp.fraction(sp.together(q))[0].is_Add


def _generators(expr: sp.Expr) -> list[sp.Expr] | None:
    """What :func:`sympy.cancel` treats as independent variables of ``expr``
    (its symbols and function values), or None if it has a radical or any
    other power that is not an integer one."""
    if any(not p.exp.is_Integer for p in expr.atoms(sp.Pow)):
        return None
    funcs = sorted(expr.atoms(sp.Function), key=sp.default_sort_key)
    return [*funcs, *sorted(expr.free_symbols, key=str)]


def _values(gens: Sequence[sp.Expr], salt: int = 0) -> dict[sp.Expr, sp.Rational]:
    return {
        g: sp.Rational(3 + (7 * n + salt) % 11, 5 + (3 * n + 2 * salt) % 7)
        for n, g in enumerate(gens)
    }


def _not_a_polynomial(expr: sp.Expr, among: Sequence[sp.Symbol] = (), tries: int = 2) -> bool:
    """True only if ``expr`` is certainly not a polynomial in its generators
    (so that ``cancel(expr)`` has a denominator that is not a number).

    A polynomial stays one when every generator but one is given a number:
    if what remains is a rational function of that one with a denominator,
    ``expr`` has one too.  Exact (rational arithmetic) and much cheaper than
    cancelling ``expr``, which is what it spares; it tries the first ``tries``
    symbols of ``among`` (the ones likely to be in a denominator), or of
    ``expr``.
    """
    gens = _generators(expr)
    if not gens:
        return False
    at = _values(gens)
    candidates = [g for g in (among or gens) if g.is_Symbol and g in at][:tries]
    for g in candidates:
        x = sp.Dummy("x")
        one = expr.xreplace({**{h: v for h, v in at.items() if h != g}, g: x})
        if one.free_symbols != {x} or one.has(sp.zoo, sp.nan, sp.oo, -sp.oo, sp.Function):
            continue  # no rational function of x alone: nothing shown
        if sp.fraction(sp.cancel(one))[1].has(x):
            return True
    return False


def _depends_on(expr: sp.Expr, x: sp.Symbol) -> bool:
    """True only if ``expr`` certainly changes with ``x`` (as a rational
    function of its generators): two exact values at a point differ."""
    gens = _generators(expr)
    if not gens or x not in gens:
        return False
    at = _values(gens)
    values = []
    for salt in (1, 2):
        v = expr.xreplace({**at, x: sp.Rational(2 + salt, 7)})
        if not v.is_Rational:
            return False
        values.append(v)
    return values[0] != values[1]


#: Above this many characters (of sympy's str) an expression is not factored
#: or collected while looking for its paper form.
BIG = 400


def _named(g: sp.Expr, ctx: PaperContext, pool) -> sp.Symbol | None:
    for sym, value in pool:
        if _maybe_equal(g, value) and equal(g, value):
            return sym
    return None


def _score(tex: str) -> float:
    """Printed width, with the paper's habits: no sum in a denominator (it
    writes (1+epsilon)^{-1}) and no fraction inside a fraction."""
    penalty = 0.0
    toks = tokens(tex)
    for n, t in enumerate(toks):
        if t in (r"\frac",):
            # the denominator group is the second brace group after \frac
            depth, groups, k, start = 0, [], n + 1, None
            while k < len(toks) and len(groups) < 2:
                if toks[k] == "{":
                    if depth == 0:
                        start = k
                    depth += 1
                elif toks[k] == "}":
                    depth -= 1
                    if depth == 0:
                        groups.append(toks[start + 1 : k])
                k += 1
            if len(groups) == 2:
                if any(x in ("+", "-") for x in groups[1][1:]):
                    penalty += 12.0
                if any(x == r"\frac" for g in groups for x in g):
                    penalty += 8.0
                if any(x in ("+", "-") for x in groups[0][1:]):
                    penalty += 6.0
    return tex_width(tex) + penalty


def paper_form(f: sp.Expr, ctx: PaperContext, printer: DockingLatexPrinter, pool=None) -> sp.Expr:
    """The best printed arrangement of ``f`` (see :func:`_score`), through the
    example's earlier named quantities as divisors or as the whole; each
    candidate is an exact rewriting of ``f``."""
    f = sp.sympify(f)
    pool = ctx.pool() if pool is None else pool
    named = _named(f, ctx, pool)
    if named is not None:
        return named
    candidates = list(_arrangements(f, ctx))
    size = _complexity(f)
    # A named quantity that divides f: the one that shortens it most.
    overs = []
    for sym, q in pool:
        if _num_is_add(q):  # an inertia-like sum divides (I_T^c); a rate multiplies
            over = sp.cancel(f * q)
            if _complexity(over) < size:
                overs.append((_complexity(over), str(sym), sym, over))
        if _not_a_polynomial(f / q, sorted(sp.sympify(q).free_symbols, key=str)):
            continue  # f/q would have a denominator: not a multiple of q
        times = sp.cancel(f / q)
        if sp.fraction(times)[1].is_number and _complexity(times) < size:
            for arr in _arrangements(times, ctx):
                candidates.append(_juxt(sp.Integer(1), [arr, sym]) if arr != 1 else sym)
    for _, _, sym, over in sorted(overs, key=lambda t: (t[0], t[1]))[:1]:
        inner = _named(over, ctx, pool)
        for arr in [inner] if inner is not None else _arrangements(over, ctx):
            candidates.append(_divide(arr, sym))
    candidates += _through_rate(f, ctx, pool)
    best, score = f, _score(printer.doprint(f))
    for cand in candidates:
        sc = _score(printer.doprint(cand))
        if sc < score - 1e-9:
            best, score = cand, sc
    return best


#: Named rates a result may be written through as a term (Eq. 58).
TERM_RATES = ("Omega_T",)


def _through_rate(f: sp.Expr, ctx: PaperContext, pool) -> list[sp.Expr]:
    """``f = rest + B x`` through a named rate x (Omega_T), when rest and B are
    short: the paper's ``b mu_0 - (a + b) Omega_T`` (Eq. 58).  B is read off a
    derivative in a symbol of x's value; the identity is exact by
    construction (rest is what remains)."""
    out = []
    size = _complexity(f)
    for name in TERM_RATES:
        sym = ctx.symbols.get(name)
        if sym is None or all(s != sym for s, _ in pool):
            continue
        value = _value_of(sym, ctx)
        for x in sorted(value.free_symbols & f.free_symbols, key=str):
            dv = sp.diff(value, x)
            if dv == 0:
                continue
            ratio = sp.diff(f, x) / dv
            if _depends_on(ratio, x) or _not_a_polynomial(ratio):
                continue  # its factored form would have x in it, or a denominator
            coeff = sp.factor(sp.cancel(ratio))
            if coeff == 0 or coeff.has(x) or not sp.fraction(coeff)[1].is_number:
                continue
            rest = sp.factor(sp.cancel(f - coeff * value))
            if _complexity(rest) + _complexity(coeff) < size / 2:
                out.append(Terms(rest, _juxt(coeff, [sym])))
            break
    return out


def _divide(arr: sp.Expr, sym: sp.Symbol) -> sp.Expr:
    r"""``arr / sym`` the paper's way: ``m(1+\epsilon)^{-1}(\mu_0/I_T^c)(bI - ai)``."""
    if isinstance(arr, Juxtapose):
        factors = list(arr.args)
        sign = []
        if factors and factors[0] == -1:
            sign, factors = [-1], factors[1:]
        if factors and not isinstance(factors[0], (Inverse, Bracket, Paren)):
            front = factors[0]
            syms = sorted((x for x in sp.Mul.make_args(front) if x.is_Symbol), key=str)
            if syms:
                s = syms[-1]
                rest = front / s
                after = 2 if len(factors) > 1 and isinstance(factors[1], Inverse) else 1
                head = [rest] if rest != 1 else []
                if rest == 1:
                    after = 1
                    return Juxtapose(*sign, s / sym, *factors[1:])
                return Juxtapose(*sign, *head, *factors[1:after], s / sym, *factors[after:])
    if isinstance(arr, sp.Mul) and arr.args[0] == -1 and isinstance(arr.args[1], Juxtapose):
        return -_divide(arr.args[1], sym)
    return arr / sym


def _label(phase: str, name: str) -> str:
    return PAPER_NAMES.get((phase, name)) or PAPER_NAMES.get(name) or fallback_latex(name)


def _phase_of_fn(fn_name: str) -> str:
    return fn_name.rsplit("_", 1)[-1]


def _prepare(fn_name: str, results: Sequence, ctx: PaperContext) -> object | None:
    """Add one example function's results to its context; the chain of the
    contact closed form (for writing results through Omega_0), if any."""
    phase = _phase_of_fn(fn_name)
    spec = _spec_for(fn_name) if phase == "contact" else None
    by_name = {r.name: r for r in results}
    for r in results:
        for s in sp.sympify(r.derived).free_symbols:
            ctx.scalars.setdefault(s.name, s)
    if spec is not None and "Omega0" in by_name:
        # Named so that it sorts after the scalars: b Omega_0, as the paper writes.
        omega = sp.Symbol("zOmega0", real=True)
        ctx.add("Omega0", by_name["Omega0"].derived, _label(phase, "Omega0"), omega)
        ctx.nu0 = sp.sympify(spec.form.input("nu0").value[2]).xreplace(dict(spec.data))
    for r in results:
        if r.name not in ctx.symbols and not isinstance(r.derived, sp.MatrixBase):
            if r.name in ("impulse", "torque", "V1", "V2", "v1", "v2"):
                continue  # phase-specific results, not named quantities
            ctx.add(r.name, r.derived, _label(phase, r.name))
    integral_tags = {r.tag for r in results if _integral(r) is not None}
    ctx.private |= {r.name for r in results if r.tag in integral_tags and r.name in ctx.symbols}
    if phase == "maneuver" and "delta" in ctx.scalars:
        # I_T^c = I^c(T) and i_T = i(T), with delta(T) = 0 (Eqs. 54, 56, 59).
        d = ctx.scalars["delta"]
        for name, at_t in (("Ic", "I_Tc"), ("i_t", "i_T")):
            if name in by_name:
                ctx.add(
                    at_t,
                    sp.factor_terms(sp.cancel(by_name[name].derived.xreplace({d: 0}))),
                    _label(phase, at_t),
                )
    if "M" in ctx.scalars and "m" in ctx.scalars and ctx.eps is None:
        ctx.eps = sp.Symbol("eps_paper", positive=True)
        ctx.values[ctx.eps] = ctx.scalars["m"] / ctx.scalars["M"]
        ctx.names[ctx.eps] = r"\epsilon"
    return spec


def _check(shown, derived, ctx: PaperContext, what: str) -> None:
    if not equal(_value_of(shown, ctx), derived):
        raise AssertionError(f"paper form of {what} does not equal the derived expression")


def _relation_rows(
    tag: str, ctx: PaperContext, printer, names: set[str]
) -> tuple[list[Row], set[str]]:
    lhs_names, rhs_terms = RELATIONS[tag]

    def sym(n: str):
        return ctx.symbols.get(n) or ctx.scalars.get(n)

    wanted = {*lhs_names, *(n for t in (rhs_terms or ()) for n in t)}
    if not all(sym(n) is not None for n in wanted) or not set(lhs_names) & names:
        return [], set()
    u_name, c_name = (lhs_names[0], lhs_names[1]) if rhs_terms is None else lhs_names[::-1]
    unknown, coefficient = sym(u_name), sym(c_name)
    value = (ctx.values[unknown] * ctx.values[coefficient]).xreplace(ctx.values)
    if rhs_terms is None:
        # Omega [coefficient, written out] = its (constant) value, Eq. (40).
        rhs = paper_form(sp.factor(sp.cancel(value)), ctx, printer, [])
        coeff_form = paper_form(ctx.values[coefficient], ctx, printer, [])
        lhs = Juxtapose(unknown, Bracket(coeff_form) if plain(coeff_form).is_Add else coeff_form)
    else:
        rhs = Terms(
            *[Juxtapose(*[sym(n) for n in t]) if len(t) > 1 else sym(t[0]) for t in rhs_terms]
        )
        lhs = Juxtapose(coefficient, unknown)
    if not equal(_value_of(lhs, ctx), _value_of(rhs, ctx)):
        raise AssertionError(f"Eq. ({tag}) does not hold for the derived values")
    return [Row(lhs, rhs)], {u_name}


def _value_of(expr, ctx: PaperContext) -> sp.Expr:
    """A shown expression with every named quantity replaced by its derived value."""
    out = plain(expr)
    for _ in range(3):  # named values may name others (I_T^c in Omega_T^c)
        out = out.xreplace(ctx.values)
    return out


# --------------------------------------------------------------------------
# Integrals over the maneuver (theta_T, Eqs. 43 and 56)


def _integral(result):
    """The :class:`derive.examples.Quadrature` of a result, if it has one."""
    return getattr(result, "integral", None)


def _theta_43(q: Callable[[str], sp.Expr]) -> sp.Expr:
    """Eq. (43): [H_0^c/(M r_g nu)] arctan[r_g (2b - D)/(2 r_g^2 + bD)]."""
    H, rg, M, nu, b, D = (q(n) for n in ("H0c", "r_g", "M", "nu", "b", "D"))
    arg = rg * (2 * b - D) / (2 * rg**2 + b * D)
    return Juxtapose(H / (M * rg * nu), sp.atan(arg, evaluate=False))


def _theta_56(q: Callable[[str], sp.Expr]) -> sp.Expr:
    """Eq. (56): delta_0/2 + (1/I_1)[(2H_0^c/mu_0) + I_2] arctan[(I_1/I_T^c) tan(delta_0/2)]."""
    d0, H, mu0, I1, I2, ITc = (q(n) for n in ("delta_0", "H0c", "mu_0", "I_1", "I_2", "I_Tc"))
    arg = I1 / ITc * sp.tan(d0 / 2)
    return Terms(
        d0 / 2, Juxtapose(1 / I1, Bracket(Terms(2 * H / mu0, I2)), sp.atan(arg, evaluate=False))
    )


#: The paper's printed form of an integral result, by equation number: the
#: arrangement of the example's named quantities (as RELATIONS are), certified
#: equal to the derived integral by :func:`equal_by_derivative` before it is
#: written.
INTEGRAL_FORMS: dict[str, Callable[[Callable[[str], sp.Expr]], sp.Expr]] = {
    "43": _theta_43,
    "56": _theta_56,
}


def _in_half_angles(expr: sp.Expr, x: sp.Symbol) -> sp.Expr:
    """Trigonometric functions of multiples of x/2 as polynomials in sin and cos
    of x/2 (tan as sin/cos), so that :func:`_is_zero` can reduce them."""
    if not any(f.has(x) for f in expr.atoms(sp.sin, sp.cos, sp.tan)):
        return expr
    w = sp.Dummy("w", real=True)
    out = expr.xreplace({x: 2 * w}).replace(sp.tan, lambda a: sp.sin(a) / sp.cos(a))
    return sp.expand_trig(out)


def _sample_points(exprs, variable: sp.Symbol, domain: sp.Interval) -> list[dict]:
    """Generic parameter values, and three values of ``variable`` inside ``domain``."""
    free = sorted(set().union(*(e.free_symbols for e in exprs)) - {variable}, key=str)
    point = {s: sp.Rational(3 + (7 * n) % 11, 5 + (3 * n) % 7) for n, s in enumerate(free)}
    lo, hi = (sp.sympify(x).xreplace(point) for x in (domain.start, domain.end))
    return [{**point, variable: lo + (hi - lo) * sp.Rational(k, 20)} for k in (3, 11, 19)]


def _is_zero(d: sp.Expr) -> bool:
    """A rational function of symbols, radicals and sines and cosines is zero:
    its numerator, reduced with sin^2 + cos^2 = 1, expands to 0.  (Unlike
    :func:`equal`, it does not expand before bringing to one fraction, which
    is what keeps the derivatives of Eq. (56) fast.)"""
    args = sorted({f.args[0] for f in d.atoms(sp.sin, sp.cos)}, key=sp.default_sort_key)
    sub, pairs = {}, []
    for n, x in enumerate(args):
        S, C = sp.Dummy(f"s{n}"), sp.Dummy(f"c{n}")
        sub[sp.sin(x)], sub[sp.cos(x)] = S, C
        pairs.append((S, C))
    num = sp.expand(sp.numer(sp.together(d.xreplace(sub))))
    for S, C in pairs:
        num = sp.rem(num, S**2 + C**2 - 1, S)
    return sp.expand(num) == 0 or equal(d, 0)


def equal_by_derivative(
    a: sp.Expr, b: sp.Expr, variable: sp.Symbol, start: sp.Expr, domain: sp.Interval
) -> bool:
    """``a == b`` as functions of ``variable`` on ``domain``.

    Two functions that are continuous on an interval, have the same
    derivative on it and agree at one point of it (``start``) are equal there.
    The value at ``start`` and the derivatives are compared exactly (with
    :func:`equal` and :func:`_is_zero`, after writing trigonometric functions
    of ``variable`` through half angles); continuity on ``domain`` is the caller's statement
    (``Quadrature.domain``), guarded here by comparing ``a`` and ``b`` at three
    points inside it: a branch jump of an arctangent would show there, since
    equal derivatives cannot see it.
    """
    at = {variable: start}
    if not equal(a.xreplace(at), b.xreplace(at)):
        return False
    if not _is_zero(_in_half_angles(sp.diff(a, variable) - sp.diff(b, variable), variable)):
        return False
    for point in _sample_points((a, b), variable, domain):
        va, vb = (complex(sp.N(x.xreplace(point), 30)) for x in (a, b))
        if abs(va - vb) > 1e-20 * max(1.0, abs(va)):
            return False
    return True


def _integral_form(res, ctx: PaperContext) -> sp.Expr:
    """The paper's form of an integral result (:data:`INTEGRAL_FORMS`), checked
    equal to the derived integral with the held constants (H_0^c) as symbols."""
    quad = _integral(res)

    def q(name: str) -> sp.Expr:
        found = ctx.symbols.get(name)
        found = ctx.scalars.get(name) if found is None else found
        if found is None:
            raise AssertionError(f"Eq. ({res.tag}) needs {name}, which the example lacks")
        return found

    shown = INTEGRAL_FORMS[res.tag](q)
    held = {}
    for sym, name, value in quad.held:
        if not equal(ctx.values[q(name)], value):
            raise AssertionError(f"{name} of Eq. ({res.tag}) is not the held constant's value")
        held[q(name)] = sym
    general = _value_of(plain(shown).xreplace(held), ctx)
    if not equal_by_derivative(general, quad.general, quad.variable, quad.start, quad.domain):
        raise AssertionError(f"paper form of Eq. ({res.tag}) does not equal the derived integral")
    values = {sym: value for sym, _, value in quad.held}
    if quad.general.xreplace(values) != res.derived:
        raise AssertionError(f"{res.name} of Eq. ({res.tag}) is not its integral's value")
    return shown


def _integral_note(quad, printer: DockingLatexPrinter) -> str:
    v, start = printer.doprint(quad.variable), printer.doprint(quad.start)
    return (
        r"The arctangent is the principal value (the paper's $0 < \tan^{-1} < \pi/2$ for a "
        "positive argument). The display and the derived integral both vanish at "
        f"${v} = {start}$ and have the same derivative in ${v}$ on "
        f"${v} \\in {printer.doprint(quad.domain)}$, where both are continuous: they are "
        "equal there (checked symbolically before the display is written)."
    )


def _is_root(expr) -> bool:
    """A square root of a rational expression (r_g, I_1): printed as its square."""
    if isinstance(expr, sp.MatrixBase):
        return False
    roots = [p for p in expr.atoms(sp.Pow) if p.exp == sp.Rational(1, 2)]
    return bool(roots) and not any(
        p.exp.is_Rational and p.exp.q == 2 for p in (expr**2).atoms(sp.Pow)
    )


def example_displays(
    fn_name: str, results: Sequence, printer: DockingLatexPrinter, ctx: PaperContext
) -> list[Display]:
    """The paper-form displays of one example function's results.

    Consecutive results with the same tag share a display.  A contact output is
    written through Omega_0 (the chain's named unknown) instead of expanded;
    named quantities of the example (H_0^c, I_0^c, I_T^c, ...) are recognised as
    factors and divisors; every display is checked equal to what derive.examples
    derived.
    """
    phase = _phase_of_fn(fn_name)
    spec = _prepare(fn_name, results, ctx)
    printer.names.update(ctx.names)
    names = {r.name for r in results}
    groups: dict[str, list[Row]] = {}
    intros: dict[str, str] = {}
    notes: dict[str, str] = {}
    hidden: set[str] = set(RELATION_RHS)
    described: dict[str, list[tuple[str, str]]] = {}
    for res in results:
        key = res.tag or f"_{res.name}"
        what = re.sub(r"^Example \d+:\s*", "", res.description)
        described.setdefault(key, []).append((_label(phase, res.name), what))
        if key not in groups:
            groups[key], intros[key] = [], ""
            if res.tag in RELATIONS:
                rows, hide = _relation_rows(res.tag, ctx, printer, names)
                groups[key] += rows
                hidden |= hide
        if res.name in hidden:
            continue
        structured = res.derived
        if spec is not None and res.name in CONTACT_OUTPUTS:
            port, comps = CONTACT_OUTPUTS[res.name]
            omega = {spec.form.output("Omega0").value[2]: ctx.symbols["Omega0"]}
            parts = [_chain_value(spec, port, k, {"Omega0"}).xreplace(omega) for k in comps]
            structured = sp.Matrix(parts) if isinstance(res.derived, sp.MatrixBase) else parts[0]
        pool = ctx.pool(before=res.name)
        if _integral(res) is not None:
            shown = _integral_form(res, ctx)
            quad = _integral(res)
            groups[key].append(
                Row(
                    _label(phase, res.name),
                    shown,
                    source=res.derived,
                    domain=(quad.variable, quad.domain),
                )
            )
            notes[key] = _integral_note(_integral(res), printer)
            continue
        if _is_root(res.derived):
            # The paper defines r_g = (I/M)^{1/2}, I_1 = [...]^{1/2}: the square is
            # a sum that can break across lines.
            square = res.derived**2
            shown = paper_form(square, ctx, printer, pool)
            _check(shown, square, ctx, f"{res.name}^2 (Eq. {res.tag})")
            groups[key].append(Row(_label(phase, res.name) + "^{2}", shown, source=square))
            continue
        if isinstance(structured, sp.MatrixBase):
            shown = sp.Matrix([paper_form(x, ctx, printer, pool) for x in structured])
        else:
            shown = paper_form(structured, ctx, printer, pool)
        _check(shown, res.derived, ctx, f"{res.name} (Eq. {res.tag or 'untagged'})")
        groups[key].append(Row(_label(phase, res.name), shown, source=res.derived))
    if phase == "maneuver" and "I_Tc" in ctx.symbols:
        # The latching values the paper names under Eqs. (56) and (59).
        rows = []
        for name in ("I_Tc", "i_T"):
            if name in ctx.symbols:
                sym = ctx.symbols[name]
                shown = paper_form(ctx.values[sym], ctx, printer, [])
                _check(shown, ctx.values[sym], ctx, name)
                rows.append(Row(_label(phase, name), shown, source=ctx.values[sym]))
        key = "_at_T"
        groups[key] = rows
        described[key] = [("", "")]
        intros[key] = (
            r"At latching $\delta(T) = 0$ (Eq.~54), which defines "
            r"$I_T^{\mathrm{c}} = I^{\mathrm{c}}(T)$ and $i_T = i(T)$:"
        )
        if notes:  # I_T^c before the integral display that uses it (Eq. 56)
            order = [k for k in groups if k != key]
            first = min(order.index(k) for k in notes)
            groups = {k: groups[k] for k in [*order[:first], key, *order[first:]]}
    displays = []
    for key, rows in groups.items():
        if not rows:
            continue
        tag = "" if key.startswith("_") else key
        items = [(lbl, what) for lbl, what in described[key] if lbl not in RELATION_RHS_LABELS]
        if key == "_at_T":
            intro, outro = intros[key], ""
        elif len(items) == 1:
            intro, outro = sentence(describe(items[0][1], EXAMPLE_WORDS)) + ":", ""
        else:
            intro = f"Eq.~({tag}):" if tag else ""
            outro = "Here " + "; ".join(
                f"${lbl}$ is {'' if re.match(r'[Mm]' + chr(39), what) else 'the '}"
                f"{describe(what, EXAMPLE_WORDS)}"
                for lbl, what in items
            )
            outro += "."
        if key in notes:
            outro = f"{outro} {notes[key]}".strip()
        displays.append(Display(tuple(rows), tag, intro, outro))
    return displays


def _section(index: int) -> tuple[str, list[Exported], dict[sp.Symbol, str]]:
    """Text, rows and printed names of section ``index`` of :func:`example_results`.

    A section depends on the earlier sections of its example only through the
    example's named quantities (:class:`PaperContext`), which :func:`_prepare`
    rebuilds from their results; so every section can be computed on its own
    (in a worker, :func:`derive.emit.parallel.forked_map`) with a fresh writer,
    and the text is the one a single writer would give.
    """
    sections = example_results()
    fn_name, title, results = sections[index]
    key = fn_name.split("_")[1]
    ctx = PaperContext()
    for earlier, _, earlier_results in sections[:index]:
        if earlier.split("_")[1] == key:
            _prepare(earlier, earlier_results, ctx)
    ew = Writer({})
    ew.text(f"\\subsection{{{escape_text(title)}}}")
    for disp in example_displays(fn_name, results, ew.printer, ctx):
        ew.display(disp)
    rows = [Exported(r.tag, r.tex, r.lhs, r.rhs, r.symbol, key, r.domain) for r in ew.rows]
    text, used = "".join(ew.parts), dict(ew.printer.used)
    if cache_dir() is not None:
        # Read back here, side by side with the other sections, so that the
        # check of the whole fragment before it is written finds every parse
        # in the cache; a section that does not round-trip fails early.
        part = Fragment(text, rows)
        part.contexts[key] = (used, dict(ctx.values))
        require_round_trip(f"latex/examples.tex ({title})", text, part)
    return text, rows, used


def _examples_fragment() -> Fragment | None:
    sections = example_results()
    if not sections:
        return None
    w = Writer({})
    w.text(HEADER.rstrip())
    w.text(f"\\section{{{PHASE_TITLES['examples']}}}")
    w.text(
        "The derivations specialised to the planar geometry of the paper's Examples 1 and 2 "
        "(Figs.~4--7), printed in the paper's form and numbered as in the paper: a planar "
        "vector is $[A_1, A_2]$, a rotation the scalar $A_3$ (the paper's Eq.~34).  Each "
        "display is checked symbolically against the derived expression before it is written."
    )
    head = w.fragment()
    # The later sections of an example recognise more named quantities and
    # take longest: started first, they balance the workers best.
    done = forked_map(_section, len(sections), order=range(len(sections) - 1, -1, -1))
    parts: list[str] = [head.text]
    rows: list[Exported] = []
    # One context per example: Omega_0 of Example 1 and of Example 2 are
    # different symbols that print alike.
    used: dict[str, dict[sp.Symbol, str]] = {}
    contexts: dict[str, PaperContext] = {}
    for (fn_name, _, results), (text, section_rows, names) in zip(sections, done, strict=True):
        key = fn_name.split("_")[1]
        _prepare(fn_name, results, contexts.setdefault(key, PaperContext()))
        used.setdefault(key, {}).update(names)
        parts.append(text)
        rows += section_rows
    frag = Fragment("".join(parts), rows)
    for key, names in used.items():
        frag.contexts[key] = (names, dict(contexts[key].values))
    return frag


#: The examples fragment being computed in a worker (:func:`prefetch_examples`).
_PREFETCHED: list[Forked] = []


def prefetch_examples() -> None:
    """Start computing :func:`examples_fragment` in a forked worker, so that the
    caller can derive the 3-D forms meanwhile (``make regenerate-equations``)."""
    if not _PREFETCHED and examples_fragment.cache_info().currsize == 0 and jobs() > 1:
        _PREFETCHED.append(Forked(_examples_fragment))


def cancel_prefetch() -> None:
    """Stop a :func:`prefetch_examples` worker whose result is not wanted."""
    while _PREFETCHED:
        _PREFETCHED.pop().cancel()


@functools.cache
def examples_fragment() -> Fragment | None:
    """The examples fragment, or None when derive.examples defines nothing
    (cached: it depends on derive.examples only).  Its sections are computed
    side by side (:func:`derive.emit.parallel.forked_map`), or it comes from
    :func:`prefetch_examples`."""
    if _PREFETCHED:
        return _PREFETCHED.pop().result()
    return _examples_fragment()
