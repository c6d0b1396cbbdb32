"""LaTeX export (issues 5, 11): round trip through sympy's parser, the paper's
equation numbers, the A4 line width, and a pdflatex compile.

The round trip reads the rows back out of the fragment *text* (as written to
generated/latex/) and parses them with ``parse_latex(..., backend="lark")``:
every row of every committed fragment must equal, at random points, the
derived expression it was printed from (derive.emit.roundtrip, which
``make regenerate-equations`` runs too); the planar contact and the examples
are also compared symbolically with the paper's equations.
"""

from __future__ import annotations

import random
import re
import shutil
import subprocess
import sys
from dataclasses import replace

import pytest
import sympy as sp

from derive.closed_form import expand_blocks
from derive.emit.latex import examples_fragment, fragments, phase_fragment, phase_of
from derive.emit.layout import LINE_BUDGET, Fragment, pieces, tex_width
from derive.emit.printer import DockingLatexPrinter
from derive.emit.roundtrip import check_fragment, parse_back, rows_in
from derive.specialise import specialised, substitute
from tests.conftest import ROOT

ALIGN = re.compile(r"\\begin\{(align\*?)\}\n(.*?)\n\\end\{\1\}", re.S)
PDFLATEX = shutil.which("pdflatex")


def display_lines(text: str) -> list[str]:
    """Every rendered line of every display, as in the file."""
    return [line for _, body in ALIGN.findall(text) for line in body.split(" \\\\\n")]


def same(a, b) -> bool:
    """``a - b`` is zero: exactly, for rational functions of the symbols and of
    sines and cosines (the numerator reduced with sin^2 + cos^2 = 1), falling
    back to ``simplify(a - b) == 0``; entrywise for vectors."""
    d = sp.sympify(a - b)
    if isinstance(d, sp.MatrixBase):
        return all(same(x, 0) for x in d)
    if d == 0:
        return True
    trig = sorted({f.args[0] for f in d.atoms(sp.sin, sp.cos)}, key=sp.default_sort_key)
    pairs, sub = [], {}
    for n, x in enumerate(trig):
        S, C = sp.Dummy(f"s{n}"), sp.Dummy(f"c{n}")
        sub[sp.sin(x)], sub[sp.cos(x)] = S, C
        pairs.append((S, C))
    num = sp.expand(sp.numer(sp.together(d.xreplace(sub))))
    for S, C in pairs:
        num = sp.rem(num, S**2 + C**2 - 1, S)
    return sp.expand(num) == 0 or sp.simplify(d) == 0


def value_of(expr, values: dict):
    """Named symbols of the text (Omega_0, epsilon, I_T^c, ...) replaced by the
    derived expressions they stand for."""
    for _ in range(4):
        expr = expr.xreplace(values)
    return expr


def same_function(a, b, x, x0) -> bool:
    """``a`` and ``b`` are the same function of ``x`` on an interval through
    ``x0`` on which both are continuous: they agree at ``x0`` and their
    derivatives in ``x`` are equal (``same``, after writing trigonometric
    functions of ``x`` through half angles, x = 2w).  Continuity is the
    caller's to know: an arctangent's branch jump is invisible to it."""
    if not same(a.xreplace({x: x0}), b.xreplace({x: x0})):
        return False
    d = sp.diff(a, x) - sp.diff(b, x)
    if any(f.has(x) for f in d.atoms(sp.sin, sp.cos, sp.tan)):
        w = sp.Dummy("w", real=True)
        d = d.xreplace({x: 2 * w}).replace(sp.tan, lambda arg: sp.sin(arg) / sp.cos(arg))
        d = sp.expand_trig(d)
    return same(d, 0)


def integrals():
    """The examples' results that integrate Omega over the maneuver (theta_T,
    Eqs. 43 and 56), keyed by their derived value."""
    from derive.examples import example_1_maneuver, example_2_maneuver

    return {
        r.derived: r.integral
        for fn in (example_1_maneuver, example_2_maneuver)
        for r in fn()
        if r.integral is not None
    }


def held_form(got, values: dict, quad):
    """A parsed integral display with the named quantities' values in, except
    the constants the integral holds (H_0^c), which become its held symbols."""
    swap = {}
    for sym, _name, value in quad.held:
        (named,) = [s for s, v in values.items() if v == value]
        swap[named] = sym
    return value_of(got.xreplace(swap), values)


def same_integral(got, values: dict, quad) -> bool:
    """A parsed arctangent display equals the derived integral: as functions of
    the moving end of the range with H_0^c held (same_function; the paper's
    forms are continuous on ``quad.domain``), and at a point inside it."""
    shown = held_form(got, values, quad)
    if not same_function(shown, quad.general, quad.variable, quad.start):
        return False
    free = sorted(shown.free_symbols | quad.general.free_symbols, key=str)
    point = {s: sp.Rational(7 + n, 5 + 2 * n) for n, s in enumerate(free)}
    lo, hi = (sp.sympify(e).xreplace(point) for e in (quad.domain.start, quad.domain.end))
    point[quad.variable] = lo + (hi - lo) * sp.Rational(2, 7)
    diff = sp.N((shown - quad.general).xreplace(point), 30)
    return abs(complex(diff)) < 1e-25


def round_trip(text: str, frag: Fragment) -> list[tuple[str, object]]:
    """Parse every row of ``text`` and check it against its source; returns
    (tag of the display, parsed relation or (label, value)) per row."""
    rows = rows_in(text)
    assert [r for _, r in rows] == [r.tex for r in frag.rows], "fragment text and rows disagree"
    parsed = []
    for (row_tag, tex), row in zip(rows, frag.rows, strict=True):
        tag = row.tag  # a display's number sits on its first row only
        assert row_tag in ("", tag)
        names, values = frag.scope(row)
        if row.lhs is None and row.rhs.has(sp.atan):
            # theta_T (Eqs. 43, 56): sympy cannot simplify one arctangent form
            # into another, so the parsed display is compared with the derived
            # integral by derivative and value at the start of the range.
            label, rhs = tex.split("&=", 1)
            got = parse_back(rhs, names)
            quad = integrals()[row.rhs]
            assert same_integral(got, values, quad), f"round trip changed {tex!r}"
            parsed.append((tag, (label.strip(), held_form(got, values, quad))))
        elif row.lhs is None:
            label, rhs = tex.split("&=", 1)
            got = parse_back(rhs, names)
            assert same(value_of(got, values), row.rhs), f"round trip changed {tex!r}"
            parsed.append((tag, (label.strip(), value_of(got, values))))
        else:
            got = parse_back(tex, names)
            assert isinstance(got, sp.Equality), tex
            assert same(got.lhs, row.lhs) and same(got.rhs, row.rhs), f"round trip changed {tex!r}"
            if values:  # an equation between named quantities (the examples)
                got = sp.Eq(value_of(got.lhs, values), value_of(got.rhs, values), evaluate=False)
                assert same(got.lhs, got.rhs), tex
            parsed.append((tag, got))
    return parsed


@pytest.fixture(scope="module")
def forms(derived_forms):
    return derived_forms  # the session's derivation (tests/conftest.py)


@pytest.fixture(scope="module")
def frags(forms):
    return fragments(forms)


@pytest.fixture(scope="module")
def planar():
    """The prescribed-contact closed form for planar bodies, as a fragment."""
    (cf,) = specialised("contact", "planar", "contact_prescribed")
    return cf, phase_fragment("contact", [cf])


# --------------------------------------------------------------------------
# What is emitted


def test_one_fragment_per_registered_phase_is_emitted(forms, frags, rendered_tree):
    """(test_golden compares the files themselves with generated/.)"""
    files = rendered_tree  # render(forms)
    # derive.frames holds the shared plumbing (Eq. 12, quaternion -> DCM), not exported
    phases = {phase_of(cf) for cf in forms.values() if cf.module != "derive.frames"}
    assert "" not in phases, "a derivation that belongs to no paper phase"
    expected = {f"latex/{p}.tex" for p in phases}
    if examples_fragment() is not None:
        expected.add("latex/examples.tex")
    assert {f for f in files if f.startswith("latex/")} == expected


def test_fragments_structure_through_named_intermediates(forms, frags):
    """The contact closed form is the chain epsilon, mu_r, ..., I_0^c, H_0^c,
    ..., not an expansion: Omega_0 is written with cofactors of I_0^c."""
    text = frags["contact"].text
    for name in (
        r"\epsilon &=",
        r"\mu_r &=",
        r"\mathbf{H}_0^{\mathrm{c}} &= \boldsymbol{\Sigma}_0 + \boldsymbol{\sigma}_0 + m\mathbf{r}",
        r"\mathbf{I}_0^{\mathrm{c}} &= \mathbf{I} + \mathbf{i}' + ",
        r"\mathbf{i}' &= \mathbf{C} \, \mathbf{i} \, \mathbf{C}^{T}",
    ):
        assert name in text
    omega = [r for r in frags["contact"].rows if r.tex.startswith(r"\Omega_{0,1} &=")][0]
    inputs = {s for p in forms["contact_prescribed"].inputs for s in p.value.free_symbols}
    assert "det_J0_1" in {str(s) for s in omega.rhs.free_symbols}
    assert not omega.rhs.free_symbols & inputs
    # Vectors bold as a whole, the CMC superscript upright (docs/notation.md).
    assert r"$\mathbf{H}_0^{\mathrm{c}}$" in text and r"$\mathbf{P}$" in text
    assert r"$\boldsymbol{\Omega}_0$" in text and r"$\boldsymbol{\nu}_0$" in text


#: The paper's equation numbers each fragment carried before issue 11 (the
#: vector forms must keep every one).
TAGS_BEFORE_ISSUE_11 = {
    "contact": {"1", "2", "2'", "3", "4", "4'", "5", "7", "8", "9", "10", "15", "16", "17", "21"},
    "maneuver": {"11", "15", "16", "17", "21", "22"},
    "latch": {"15", "16", "18", "24", "25", "26", "27", "28", "29", "30", "31", "32"},
    "examples": {
        "37", "40", "43", "45", "46", "47", "48", "51a", "51b", "53", "56", "57", "58", "59",
        "60",
    },
}  # fmt: skip

#: The governing equations, by fragment, that print in vector form.
GOVERNING = {
    "contact": ["1", "2", "3", "4", "2'", "4'", "9"],
    "maneuver": ["16", "17"],
    "latch": ["29"],
}


TAG_OR_CF = r"\\tag\{([^{}]*)\}|\\tag\*\{cf\.~\(([^{}]*)\)\}"


def test_every_paper_equation_number_is_kept(frags):
    for phase, before in TAGS_BEFORE_ISSUE_11.items():
        committed = (COMMITTED / f"{phase}.tex").read_text()
        # printed as the number, or as "cf. (N)" where another display has it
        # (tests/test_latex_document.py: no number labels two displays)
        now = {a or b for a, b in re.findall(TAG_OR_CF, committed)}
        assert before <= now, (phase, sorted(before - now))


def test_governing_equations_print_in_vector_form(frags):
    """Eqs. (1)-(4), (2'), (4'), (9), (16), (17), (29): one vector row each,
    with cross products and contractions, no components."""
    for phase, tags in GOVERNING.items():
        rows = [
            (r.tag, r.tex) for r in frags[phase].rows if r.blocks is not None and r.lhs is not None
        ]
        for tag in tags:
            texs = [tex for t, tex in rows if t == tag]
            assert texs, (phase, tag)
            for tex in texs:
                assert r"\times" in tex or r"\cdot" in tex or tag in ("1", "4", "9"), (tag, tex)
                assert not re.search(r"_\{[^{}]*,\d+\}", tex), (tag, tex)  # no component


def test_the_vector_reader_catches_a_swapped_cross_product(frags):
    """Reading back is not printing again: q x Omega instead of Omega x q in
    the latch fragment's Eq. (25) fails the check."""
    frag = frags["latch"]
    good = r"\boldsymbol{\Omega}_T \times \mathbf{q}_T \tag{25}"
    bad_text = r"\mathbf{q}_T \times \boldsymbol{\Omega}_T \tag{25}"
    assert frag.text.count(good) == 1
    swap = good.removesuffix(r" \tag{25}"), bad_text.removesuffix(r" \tag{25}")
    rows = [replace(r, tex=r.tex.replace(*swap)) if r.tag == "25" else r for r in frag.rows]
    bent = Fragment(frag.text.replace(good, bad_text), rows, frag.names, vectors=frag.vectors)
    bad = check_fragment("latch.tex", bent.text, bent)
    assert len(bad) == 1 and str(bad[0]).startswith("latch.tex, Eq. (25): read back ")


# --------------------------------------------------------------------------
# Round trip

COMMITTED = ROOT / "generated" / "latex"


@pytest.mark.parametrize("phase", ["contact", "maneuver", "latch", "examples"])
def test_every_display_of_the_committed_fragment_round_trips(frags, phase):
    """Every row of generated/latex/<phase>.tex, read back with sympy's lark
    parser, equals what it was printed from at random points (rel. 1e-12)."""
    if phase not in frags:
        pytest.skip(f"no {phase} fragment is emitted")
    text = (COMMITTED / f"{phase}.tex").read_text()
    assert len(rows_in(text)) == len(frags[phase].rows) > 0
    bad = check_fragment(f"generated/latex/{phase}.tex", text, frags[phase])
    assert not bad, "\n".join(map(str, bad))


def test_the_round_trip_catches_a_lost_parenthesis(forms):
    """The old printer's fault (issue 11): a broken product whose front factor
    is a sum, printed without its parentheses, as the old latch.tex printed the
    latch energy loss in components.  Put back into that row, it fails the
    check, which names the file, the equation and the two values."""
    frag = phase_fragment("latch", [forms["latch"]])  # in components
    good = r"\frac{\Omega_{T,1} - \Omega^{\mathrm{c}}_{T,1}}{2} \bigl("
    old = r"\frac{\Omega_{T,1}}{2} - \frac{\Omega^{\mathrm{c}}_{T,1}}{2} \bigl("
    (row,) = [r for r in frag.rows if good in r.tex]

    def alone(r):
        text = "\\begin{align*}\n" + r.tex + "\n\\end{align*}\n"
        return check_fragment("latch.tex", text, Fragment(text, [r], frag.names))

    assert alone(row) == []
    bad = alone(replace(row, tex=row.tex.replace(good, old)))
    assert len(bad) == 1, bad
    assert str(bad[0]).startswith("latch.tex, untagged display: read back ")
    assert float(bad[0].shown) != pytest.approx(float(bad[0].derived), rel=1e-6)


def test_a_broken_product_keeps_the_sum_in_front_of_it_together():
    """A product broken across lines whose other factors hold a sum: that
    front factor stays one group, never a/2 - b/2 (c + ...)."""
    a, b, *cs = sp.symbols("a b c1:30")
    inner = sp.Add(*[c * x for c, x in zip(cs[:-1], cs[1:], strict=True)])
    printer = DockingLatexPrinter()
    cases = {
        sp.Mul(sp.Rational(1, 2), a - b, inner): r"\frac{a - b}{2} \bigl(",  # as in latch.tex
        sp.Add(a / 2, -b / 2) * inner: r"\left(\frac{a}{2} - \frac{b}{2}\right) \bigl(",
        -sp.Mul(a - b, inner) / (1 + b): r"- \frac{a - b}{1 + b} \bigl(",
    }
    for expr, start in cases.items():
        chunks = pieces(expr, printer, 30)
        assert len(chunks) > 1 and chunks[0].startswith(start), chunks[0]
        back = parse_back(" ".join(chunks), printer.used)
        assert sp.expand(back - expr) == 0


@pytest.fixture(scope="module")
def planar_parsed(planar):
    cf, frag = planar
    return round_trip(frag.text, frag)


def test_planar_contact_round_trips_through_sympys_parser(planar_parsed):
    assert len(planar_parsed) > 30


def test_planar_contact_equation_numbers_are_the_papers(planar, planar_parsed):
    """Rows under \\tag{N} are the paper's Eq. (N), written here from the paper
    in terms of the inputs and the unknowns (V0, v0, Omega0, omega0, I_c):
    after the named definitions are expanded, they agree."""
    cf, frag = planar
    parsed = planar_parsed
    syms = {s.name: s for p in [*cf.inputs, *cf.outputs] for s in p.value.free_symbols}
    syms |= {s.name: s for b in cf.blocks for s in b.symbols.free_symbols}
    unknown_ports = ("V0", "v0", "Omega0", "omega0", "impulse")
    unknowns = {s for p in cf.outputs if p.name in unknown_ports for s in p.value.free_symbols}
    definitions = [b for b in cf.blocks if not set(b.symbols) & unknowns]

    def expand(e: sp.Expr) -> sp.Expr:
        return expand_blocks(e, definitions)

    def vec(name: str) -> sp.Matrix:
        return sp.Matrix([syms[f"{name}_1"], syms[f"{name}_2"], 0])

    def rot(name: str) -> sp.Matrix:
        return sp.Matrix([0, 0, syms[f"{name}_3"]])

    M, m, I33, i33, d = (syms[n] for n in ("M", "m", "I_33", "i_33", "delta0"))
    U0, u0, V0, v0, Ic, qdot_c = (vec(n) for n in ("U0", "u0", "V0", "v0", "Ic", "qdot_c"))
    Lam, lam, Om, om, nu = (rot(n) for n in ("Lambda0", "lambda0", "Omega0", "omega0", "nu0"))
    C = sp.Matrix([[sp.cos(d), -sp.sin(d), 0], [sp.sin(d), sp.cos(d), 0], [0, 0, 1]])
    P, p = -vec("cM"), -C * vec("rho")  # Fig. 1: from the contact point
    q = p - P
    Sig, sig = I33 * Lam, i33 * lam  # Eqs. (7), (8), planar
    H0, h0 = I33 * Om, i33 * om  # Eqs. (5), (6)
    eps = m / M
    mu_r = m / (1 + eps)
    relations = {  # the paper's Eqs. (1)-(4), (9) as lhs - rhs
        "1": M * U0 + m * u0 - (M * V0 + m * v0),
        "2": (Sig + M * P.cross(U0))
        + (sig + m * p.cross(u0))
        - (H0 + M * P.cross(V0))
        - (h0 + m * p.cross(v0)),
        "3": (v0 + p.cross(om)) - (V0 + P.cross(Om)) - qdot_c,
        "4": om - Om - nu,
        "9": M * U0 + Ic - M * V0,  # a governing equation of the torque-free model only
    }
    for tag, residual in relations.items():
        got = [g.lhs - g.rhs for t, g in parsed if t == tag and isinstance(g, sp.Equality)]
        if tag == "9" and not got:
            continue
        want = [r for r in residual if r != 0]
        assert len(got) == len(want), tag
        for a, b in zip(got, want, strict=True):
            # "before = after" or "after = before": the same equation either way
            assert same(expand(a), b) or same(expand(a), -b), (tag, a)
    defined = {  # (tag, defined symbol) -> the paper's value
        ("15", "eps_1"): eps,
        ("16", "mu_r_1"): mu_r,
        ("17", "H0c_3"): (Sig + sig + mu_r * q.cross(u0 - U0))[2],
        ("7", "Sigma0_3"): Sig[2],
        ("8", "sigma0_3"): sig[2],
        ("5", "H0_3"): H0[2],
    }
    values = {
        (row.tag, row.symbol.name): got[1]
        for row, (_, got) in zip(frag.rows, parsed, strict=True)
        if row.symbol is not None
    }
    for key, value in defined.items():
        assert key in values, key
        assert same(expand(values[key]), value), key
    # Eq. (10): the torque on M, tau = H0 - Sigma0 - I_c x P (an output row).
    (torque,) = [got[1] for tag, got in parsed if tag == "10" and got[0] == r"\tau_{c,3}"]
    assert same(expand(torque), (H0 - Sig - Ic.cross(P))[2])


@pytest.fixture(scope="module")
def examples():
    frag = examples_fragment()
    if frag is None:
        pytest.skip("derive.examples defines no example results")
    text = (ROOT / "generated" / "latex" / "examples.tex").read_text()
    assert text == frag.text
    return frag, round_trip(text, frag)


def test_examples_round_trip_through_sympys_parser(examples):
    frag, parsed = examples
    assert len(parsed) == len(frag.rows) > 20


#: The paper's numbered results that derive.examples provides.
EXAMPLE_TAGS = {
    "37", "40", "43", "45", "46", "47", "48", "51a", "51b", "53", "56", "57", "58", "59", "60",
}  # fmt: skip


def test_examples_equation_numbers_are_the_papers(examples):
    """Each tagged display of the examples is the paper's equation of that
    number: the values below are typed from the paper (Eqs. 37, 40, 43, 45,
    47, 48, 51a, 51b, 53, 56, 57, 59, 60 and the definitions under them)."""
    from derive.examples import EX1, EX2, MOTION

    frag, parsed = examples
    tags = {t for t, _ in parsed if t}
    assert EXAMPLE_TAGS <= tags
    assert tags <= EXAMPLE_TAGS, "a display numbered with no paper equation"
    value: dict[tuple[str, str], object] = {}
    relations: dict[str, sp.Equality] = {}
    for tag, got in parsed:
        if isinstance(got, sp.Equality):
            relations[tag] = got
        else:
            value[(tag, got[0])] = got[1]

    e1, e2, t, delta = EX1, EX2, MOTION.t, MOTION.delta
    Omega0_1 = e1.I * e1.lambda_0 / (2 * (e1.I + e1.M * e1.b**2))  # (37)
    eps = e2.m / e2.M
    mu = e2.m / (1 + eps)  # m (1 + eps)^-1
    d = e2.delta_0
    I0c = e2.I + e2.i + mu * (e2.a**2 + e2.b**2 + 2 * e2.a * e2.b * sp.cos(d))
    i0 = e2.i + mu * e2.b * (e2.a * sp.cos(d) + e2.b)
    H0c = -mu * (e2.a * e2.u_0 + e2.b * e2.U_0) * sp.sin(d)
    Omega0_2 = (i0 * e2.mu_0 + H0c) / I0c  # (51b)
    Ic_t = e2.I + e2.i + mu * (e2.a**2 + e2.b**2 + 2 * e2.a * e2.b * sp.cos(delta))
    i_t = e2.i + mu * e2.b * (e2.a * sp.cos(delta) + e2.b)
    ITc, iT = Ic_t.subs(delta, 0), i_t.subs(delta, 0)
    u0, U0, b, a = e2.u_0, e2.U_0, e2.b, e2.a
    paper = {
        ("37", "V_1"): e1.U_0 - e1.b * Omega0_1,
        ("37", "V_2"): -e1.nu / 2,
        ("37", "v_1"): e1.U_0 + e1.b * Omega0_1,
        ("37", "v_2"): e1.nu / 2,
        ("37", r"\Omega_0"): Omega0_1,
        ("45", r"I^{\mathrm{c}}"): 2 * e1.I + e1.M / 2 * (2 * e1.b - e1.nu * t) ** 2,
        ("47", r"\Omega_T^{\mathrm{c}}"): e1.I * e1.lambda_0 / (2 * e1.I + e1.M * e1.D**2 / 2),
        ("48", r"\mathbf{I}_L"): sp.Matrix([0, e1.M * e1.nu / 2]),
        ("48", r"\tau_L"): -e1.M * e1.nu * e1.a / 2,
        ("51a", "V_1"): (U0 + eps * u0 * sp.cos(d) - eps * b * (Omega0_2 - e2.mu_0) * sp.sin(d))
        / (1 + eps),
        ("51a", "V_2"): eps
        / (1 + eps)
        * (u0 * sp.sin(d) + a * Omega0_2 + b * (Omega0_2 - e2.mu_0) * sp.cos(d)),
        ("51a", "v_1"): (U0 + eps * u0 * sp.cos(d) + b * (Omega0_2 - e2.mu_0) * sp.sin(d))
        / (1 + eps),
        ("51a", "v_2"): (eps * u0 * sp.sin(d) - a * Omega0_2 - b * (Omega0_2 - e2.mu_0) * sp.cos(d))
        / (1 + eps),
        ("51b", r"I_0^{\mathrm{c}}"): I0c,
        ("51b", "i_0"): i0,
        ("51b", r"H_0^{\mathrm{c}}"): H0c,
        ("53", r"I^{\mathrm{c}}"): Ic_t,
        ("53", "i(t)"): i_t,
        ("57", r"\Omega_T^{\mathrm{c}}"): H0c / ITc,
        ("60", r"\mathbf{I}_L"): sp.Matrix([0, mu * (e2.mu_0 / ITc) * (b * e2.I - a * e2.i)]),
        ("60", r"\tau_L"): -(e2.mu_0 / ITc) * (e2.I * e2.i + mu * (b**2 * e2.I + a**2 * e2.i)),
    }
    # Eqs. (43) and (56) with H_0^c held as a symbol (the theta_T rows are read
    # back that way, see round_trip), and the abbreviations printed with them.
    Hc = MOTION.Hc
    rg = sp.sqrt(e1.I / e1.M)
    I1_sq = (e2.I + e2.i) ** 2 + 2 * (e2.I + e2.i) * mu * (a**2 + b**2) + mu**2 * (a**2 - b**2) ** 2
    I1, I2 = sp.sqrt(I1_sq), e2.i - e2.I + mu * (b**2 - a**2)
    paper |= {
        ("43", "r_g^{2}"): rg**2,
        ("43", r"H_0^{\mathrm{c}}"): e1.I * e1.lambda_0,  # Eq. (40)
        ("56", "I_1^{2}"): I1_sq,
        ("56", "I_2"): I2,
    }
    theta_43 = (
        Hc / (e1.M * rg * e1.nu) * sp.atan(rg * (2 * e1.b - e1.D) / (2 * rg**2 + e1.b * e1.D))
    )
    theta_56 = d / 2 + (1 / I1) * (2 * Hc / e2.mu_0 + I2) * sp.atan(I1 / ITc * sp.tan(d / 2))
    for key, want in paper.items():
        assert key in value, key
        assert same(value[key], want), key
    # Both vanish where the range is empty (D = 2b, delta_0 = 0) and the paper's
    # arguments are continuous on it (D > 0, |delta_0| < pi).
    assert same_function(value[("43", r"\theta_T")], theta_43, e1.D, 2 * e1.b)
    assert same_function(value[("56", r"\theta_T")], theta_56, d, 0)
    # The paper's equations between named quantities, Eqs. (40), (51b), (53),
    # (59), with the named quantities' derived values substituted.
    assert same(relations["51b"].lhs, I0c * Omega0_2)
    assert same(relations["51b"].rhs, i0 * e2.mu_0 + H0c)
    assert same(relations["40"].rhs, e1.I * e1.lambda_0)  # = H_0^c of Example 1
    assert same(relations["53"].rhs, i_t * e2.mu_0 + H0c)
    assert same(relations["59"].lhs, ITc * (iT * e2.mu_0 + H0c) / ITc)


def test_docs_show_the_exported_example_2_latch_result(examples):
    """docs/derivation.md carries the current (60) display verbatim, beside the
    paper's Eq. (60) (regenerate with `make docs` when it changes)."""
    frag, _ = examples
    (env60,) = [
        env
        for env in re.findall(r"\\begin\{align\}\n.*?\n\\end\{align\}", frag.text, re.S)
        if r"\tag{60}" in env
    ]
    md = (ROOT / "docs" / "derivation.md").read_text()
    assert env60 in md
    assert "(60)" in md and (ROOT / "docs" / "example2-latch.png").is_file()


# --------------------------------------------------------------------------
# Width: every display line fits A4 (25 mm margins)


def visible_chars(line: str) -> int:
    """Characters a reader sees: commands count one, markup none."""
    line = re.sub(r"\\(?:left|right|bigl|bigr|mathrm|mathbf|boldsymbol|notag|quad)\b", "", line)
    line = re.sub(r"\\tag\*?\{[^}]*\}", "", line)
    line = re.sub(r"\\[A-Za-z]+", "x", line)
    return len(re.sub(r"[\s{}_^&]", "", line))


def test_no_display_line_is_wider_than_a4(frags, planar):
    texts = [f.text for f in frags.values()] + [planar[1].text]
    assert "examples" in frags or examples_fragment() is None
    for text in texts:
        for line in display_lines(text):
            # a number sits in the margin: tex_width counts \tag{N} as nothing, so
            # "cf. (N)" (\tag*{...}) too
            body = re.sub(r"\\tag\*\{[^{}]*\}", "", line)
            assert tex_width(body) <= LINE_BUDGET + 1e-9, line
            assert visible_chars(line) <= 110, line


# --------------------------------------------------------------------------
# Specialisation on the fly


def _numbers(cf, structure: str, rng: random.Random) -> dict[sp.Symbol, float]:
    """Random inputs of the general contact form, restricted by hand to
    ``structure`` (translations in the X1-X2 plane, rotations about X3, ...)."""
    values: dict[sp.Symbol, float] = {}
    angle = rng.uniform(-1, 1)
    c, s = sp.cos(angle), sp.sin(angle)
    rot = sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    for port in cf.inputs:
        cols = port.shape[1]
        for n, e in enumerate(port.flat()):
            j, k = divmod(n, cols)
            if not isinstance(e, sp.Symbol) or e in values:
                continue
            x = rng.uniform(0.5, 2.0)
            if port.name in ("I", "i"):
                x = 3.0 + rng.random() if j == k else 0.1 * rng.random()
                if j != k and (structure == "diagonal" or (structure == "planar" and 2 in (j, k))):
                    x = 0.0
            elif port.name == "C":
                x = float(rot[j, k]) if structure == "planar" else x
            elif structure == "planar" and port.name in ("Lambda0", "lambda0", "nu0"):
                x = x if j == 2 else 0.0
            elif structure == "planar" and port.shape == (3, 1):
                x = x if j < 2 else 0.0
            values[e] = x
    values[sp.Symbol("delta0", real=True)] = angle
    return values


def _evaluate(cf, values: dict[sp.Symbol, float]) -> list[float]:
    env = {s: sp.Float(v, 30) for s, v in values.items()}
    for blk in cf.blocks:
        for s, v in blk.pairs():
            env[s] = sp.N(v.xreplace(env), 30)
    return [float(sp.N(e.xreplace(env), 30)) for p in cf.outputs for e in p.flat()]


@pytest.mark.parametrize("structure", ["planar", "diagonal"])
def test_specialised_contact_equals_the_general_form_on_such_bodies(forms, structure):
    general = forms["contact_prescribed"]
    rng = random.Random(5)
    values = _numbers(general, structure, rng)
    want = _evaluate(general, values)
    routes = [substitute(general, structure)]
    if structure == "diagonal":  # contact.py re-derives diagonal bodies itself
        routes += specialised("contact", structure, "contact_prescribed", route="rederive")
    for cf in routes:
        got = _evaluate(cf, values)
        assert got == pytest.approx(want, rel=1e-12, abs=1e-12)
    if structure == "planar":
        # Structural zeros are dropped, not carried: fewer named entries remain.
        kept = sum(len(b.pairs()) for b in routes[0].blocks)
        assert kept < sum(len(b.pairs()) for b in general.blocks)


# --------------------------------------------------------------------------
# Compile


def _compile(tmp_path, name: str, source: str) -> str:
    (tmp_path / f"{name}.tex").write_text(source)
    out = subprocess.run(
        [PDFLATEX, "-interaction=nonstopmode", "-halt-on-error", f"{name}.tex"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    log = (tmp_path / f"{name}.log").read_text(errors="replace")
    assert out.returncode == 0, log[-3000:]
    assert not re.search(r"^! ", log, re.M), log[-3000:]
    return log


def _overfull(log: str) -> list[float]:
    return [float(x) for x in re.findall(r"Overfull \\[hv]box \(([\d.]+)pt too", log)]


@pytest.mark.skipif(PDFLATEX is None, reason="no TeX engine (pdflatex) installed")
def test_standalone_document_compiles_without_overfull_lines(tmp_path):
    import docking

    log = _compile(tmp_path, "derivation", docking.latex("all", standalone=True))
    assert [w for w in _overfull(log) if w > 10.0] == []


@pytest.mark.skipif(PDFLATEX is None, reason="no TeX engine (pdflatex) installed")
def test_specialise_cli_prints_a_document_that_compiles(tmp_path):
    out = tmp_path / "planar.tex"
    res = subprocess.run(
        [sys.executable, "-m", "derive.specialise", "--phase", "contact", "--structure",
         "planar", "--standalone", "-o", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    text = out.read_text()
    assert r"\Omega_{0,3} &=" in text and r"\Omega_{0,1} &=" not in text  # planar
    log = _compile(tmp_path, "planar", text)
    assert [w for w in _overfull(log) if w > 10.0] == []


# --------------------------------------------------------------------------
# Runtime API (no sympy)

API_SCRIPT = r"""
import builtins, sys
real_import = builtins.__import__
def guarded(name, *a, **k):
    if name == "sympy" or name.startswith("sympy."):
        raise ImportError("sympy is blocked in this test")
    return real_import(name, *a, **k)
builtins.__import__ = guarded
import docking
from docking.io.latex import PHASES, available
doc = docking.latex("all", standalone=True)
assert doc.startswith("\\documentclass") and doc.rstrip().endswith("\\end{document}")
for phase in available():
    assert docking.latex(phase) in docking.latex("all")
    assert docking.latex(phase) in docking.latex(phase, standalone=True)
for bad in ("Contact", "everything", "", None):
    try:
        docking.latex(bad)
    except ValueError as exc:
        assert str(exc).startswith("phase:"), exc
    else:
        raise AssertionError(bad)
print("ok", ",".join(available()))
"""


def test_runtime_latex_reads_shipped_fragments_without_sympy():
    out = subprocess.run(
        [sys.executable, "-c", API_SCRIPT], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    shipped = sorted(p.stem for p in (ROOT / "generated" / "latex").glob("*.tex"))
    assert out.stdout.split()[0] == "ok"
    assert sorted(out.stdout.split()[1].split(",")) == shipped
