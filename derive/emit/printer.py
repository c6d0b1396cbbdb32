"""The project's LaTeX printer: symbol names (docs/notation.md) and arranged expressions.

- :func:`symbol_names` maps derive's symbols to their printed spelling: a
  vector or tensor is bold as a whole (the ``latex`` of its Port or Block) and
  its components carry the index after the subscript, so ``Omega0_1`` prints
  ``\\Omega_{0,1}``, ``J0_12`` ``I^{\\mathrm{c}}_{0,12}``;
- :class:`DockingLatexPrinter` is sympy's LatexPrinter with those names;
- :class:`Juxtapose`, :class:`Inverse`, :class:`Bracket`, :class:`Paren` and
  :class:`Terms` are arranged expressions (the paper's ``m(1+\\epsilon)^{-1}(...)``)
  that print in the given order; :func:`plain` is their ordinary value;
- :func:`escape_text` and :func:`describe` turn descriptions into LaTeX text.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

import sympy as sp
from sympy.printing.latex import LatexPrinter

from derive.closed_form import ClosedForm

_GREEK = {
    "alpha", "beta", "gamma", "delta", "epsilon", "zeta", "eta", "theta", "kappa",
    "lambda", "mu", "nu", "xi", "pi", "rho", "sigma", "tau", "upsilon", "phi", "chi",
    "psi", "omega", "Gamma", "Delta", "Theta", "Lambda", "Xi", "Pi", "Sigma",
    "Upsilon", "Phi", "Psi", "Omega",
}  # fmt: skip
#: Scalar names that do not follow the ``head<digits>_<sub>`` pattern.
_SPECIAL = {
    "eps": r"\epsilon",
    "closing_rate": r"\nu",
    "rotation_rate": r"\mu_{0}",
}
_WRAPPER = re.compile(r"\\(?:mathbf|boldsymbol|bm)\{((?:[^{}]|\{[^{}]*\})*)\}")


def _unbold(tex: str) -> str:
    def plain(m: re.Match) -> str:
        # \Delta\mathbf{H} must not become \DeltaH
        glue = " " if m.start() > 0 and m.string[m.start() - 1].isalpha() else ""
        return glue + m.group(1)

    while True:
        new = _WRAPPER.sub(plain, tex)
        if new == tex:
            return tex.strip()
        tex = new


def _split_scripts(tex: str) -> tuple[str, str, str]:
    """``base_{sub}^{sup}`` -> (base, sub, sup), scripts at brace depth 0."""
    depth = 0
    for n, ch in enumerate(tex):
        if ch == "{":
            depth += 1
        elif ch == "}":
            depth -= 1
        elif ch in "_^" and depth == 0:
            base, rest = tex[:n], tex[n:]
            break
    else:
        return tex, "", ""
    scripts = {"_": "", "^": ""}
    k = 0
    while k < len(rest):
        kind = rest[k]
        k += 1
        if rest[k] == "{":
            depth, start = 0, k
            while True:
                depth += {"{": 1, "}": -1}.get(rest[k], 0)
                k += 1
                if depth == 0:
                    break
            scripts[kind] = rest[start + 1 : k - 1]
        elif rest[k] == "\\":
            m = re.match(r"\\[A-Za-z]+", rest[k:])
            scripts[kind] = m.group(0)
            k += len(m.group(0))
        else:
            scripts[kind] = rest[k]
            k += 1
    return base, scripts["_"], scripts["^"]


def component_latex(whole: str, index: str) -> str:
    """A component of a bold vector or tensor: the index joins the subscript.

    ``component_latex(r"\\boldsymbol{\\Omega}_0", "1") == r"\\Omega_{0,1}"``,
    ``component_latex(r"\\mathbf{I}_0^{\\mathrm{c}}", "12") ==
    r"I^{\\mathrm{c}}_{0,12}"``.
    """
    base, sub, sup = _split_scripts(_unbold(whole))
    sub = f"{sub},{index}" if sub else index
    return base + (f"^{{{sup}}}" if sup else "") + f"_{{{sub}}}"


def fallback_latex(name: str) -> str:
    """LaTeX for a symbol that no Port or Block names: ``delta0`` -> ``\\delta_{0}``."""
    if name in _SPECIAL:
        return _SPECIAL[name]
    m = re.fullmatch(r"([A-Za-z]+?)(\d*)((?:_[A-Za-z0-9]+)*)", name)
    if not m:
        return r"\mathit{" + re.sub(r"[^A-Za-z]", "", name) + "}"
    head, digits, rest = m.groups()
    subs = [s for s in [digits, *rest.split("_")] if s]
    accent = ""
    for suffix, acc in (("ddot", r"\ddot"), ("dot", r"\dot")):
        if head.endswith(suffix) and len(head) > len(suffix):
            head, accent = head[: -len(suffix)], acc
            break
    if head in _GREEK:
        body = "\\" + head
    elif head in ("eps",):
        body = r"\epsilon"
    elif len(head) == 1:
        body = head
    else:
        body = r"\mathit{" + head + "}"
    if accent:
        body = f"{accent}{{{body}}}"
    subs = ["\\" + x if x in _GREEK else x for x in subs]
    return body + (f"_{{{','.join(subs)}}}" if subs else "")


def _index(sym: sp.Symbol) -> str:
    return sym.name.rsplit("_", 1)[-1]


def symbol_names(forms: Iterable[ClosedForm]) -> dict[sp.Symbol, str]:
    """Map derive's symbols to LaTeX, from the Ports and Blocks that own them.

    A 1x1 port or block is its own ``latex``; an entry of a vector or tensor is
    :func:`component_latex` of it.  Symbols nobody owns (the angle of a planar
    DCM, say) are left to :func:`fallback_latex`.
    """
    names: dict[sp.Symbol, str] = {}
    for cf in forms:
        owners: list[tuple[sp.Matrix, str]] = [(p.value, p.latex) for p in cf.inputs]
        owners += [(p.value, p.latex) for p in cf.outputs]
        owners += [(b.symbols, b.latex) for b in cf.blocks]
        for values, latex in owners:
            if not latex:
                continue
            for entry in values:
                if not isinstance(entry, sp.Symbol) or entry in names:
                    continue
                if values.rows * values.cols == 1:
                    names[entry] = latex
                elif re.fullmatch(r".+_\d+", entry.name):
                    names[entry] = component_latex(latex, _index(entry))
    return names


# --------------------------------------------------------------------------
# Printer


class DockingLatexPrinter(LatexPrinter):
    """sympy's LatexPrinter with the project's symbol names.

    Every symbol printed is recorded in :attr:`used` (what :func:`parse_back`
    needs to map parsed names back); a sum starts with a positive term where
    it has one (``V - U``, not ``- U + V``).
    """

    def __init__(self, names: dict[sp.Symbol, str] | None = None, **settings):
        super().__init__({"inv_trig_style": "full", **settings})
        self.names = dict(names or {})
        self.used: dict[sp.Symbol, str] = {}

    def spell(self, sym: sp.Symbol) -> str:
        tex = self.names.get(sym) or fallback_latex(sym.name)
        self.used[sym] = tex
        return tex

    def _print_Symbol(self, expr: sp.Symbol, style: str = "plain") -> str:
        return self.spell(expr)

    def parenthesize_super(self, s: str) -> str:
        # A prime is a superscript too: i'_{11}^{2} would be a double superscript.
        if "^" in s or "'" in s:
            return self._add_parens(s)
        return s

    def ordered_terms(self, expr: sp.Add) -> list[sp.Expr]:
        terms = list(self._as_ordered_terms(expr, order=None))
        if len(terms) == 2 and terms[1].is_number and terms[1] > 0:
            return [terms[1], terms[0]]  # 1 + epsilon, as the paper writes it
        for n, term in enumerate(terms):
            if not term.could_extract_minus_sign():
                return [term, *terms[:n], *terms[n + 1 :]]
        return terms

    def _print_Add(self, expr: sp.Add, order=None) -> str:
        tex = ""
        for n, term in enumerate(self.ordered_terms(expr)):
            if n == 0:
                pass
            elif term.could_extract_minus_sign():
                tex += " - "
                term = -term
            else:
                tex += " + "
            term_tex = self._print(term)
            if self._needs_add_brackets(term):
                term_tex = rf"\left({term_tex}\right)"
            tex += term_tex
        return tex


_TEXT_ESCAPES = {
    "\\": r"\textbackslash{}", "_": r"\_", "^": r"\^{}", "&": r"\&", "%": r"\%",
    "#": r"\#", "$": r"\$", "{": r"\{", "}": r"\}", "~": r"\~{}",
}  # fmt: skip


def escape_text(text: str) -> str:
    """Plain text for a LaTeX paragraph (descriptions carry ``_``, ``^``, ...)."""
    return "".join(_TEXT_ESCAPES.get(ch, ch) for ch in text)


def inline_math(tex: str) -> str:
    return f"${tex}$" if tex else ""


#: Formulas that derive's descriptions write in ASCII, as math (docs/notation.md).
ASCII_MATH = {
    "C i C^T nu + mu_r q x qdot'": r"\mathbf{C} \, \mathbf{i} \, \mathbf{C}^{T} \boldsymbol{\nu}"
    r" + \mu_r \mathbf{q} \times \dot{\mathbf{q}}'",
    "I + C i C^T + mu_r(|q|^2 1 - q q^T)": r"\mathbf{I} + \mathbf{C} \, \mathbf{i} \, "
    r"\mathbf{C}^{T} + \mu_r \left(\left|\mathbf{q}\right|^{2} \mathbf{1} - \mathbf{q} \, "
    r"\mathbf{q}^{T}\right)",
    "C_T i C_T^T": r"\mathbf{C}_T \, \mathbf{i} \, \mathbf{C}_T^{T}",
    "C i C^T": r"\mathbf{C} \, \mathbf{i} \, \mathbf{C}^{T}",
    "I^-1 [P]x^T": r"\mathbf{I}^{-1} \left[\mathbf{P}\right]_{\times}^{T}",
    "i'^-1 [p]x": r"\mathbf{i}'^{-1} \left[\mathbf{p}\right]_{\times}",
    "m r = mu_r q = -M R": r"m\mathbf{r} = \mu_r \mathbf{q} = -M \mathbf{R}",
    "M m/(M+m) = m/(1+eps)": r"M m/(M+m) = m/(1+\epsilon)",
    "m/M": "m/M",
    "C rho": r"\mathbf{C} \, \boldsymbol{\rho}",
    "u0 - U0": r"\mathbf{u}_0 - \mathbf{U}_0",
    "v0 - V0": r"\mathbf{v}_0 - \mathbf{V}_0",
    "H0 - Sigma0 = I_c x P + tau_c": r"\mathbf{H}_0 - \boldsymbol{\Sigma}_0 = \mathbf{I}_c "
    r"\times \mathbf{P} + \boldsymbol{\tau}_c",
    "qdot_m - qdot_c": r"\dot{\mathbf{q}}_c^- - \dot{\mathbf{q}}_c",
    "1/2 quat x [0, Omega]": r"\tfrac{1}{2} \boldsymbol{\eta} \otimes "
    r"\left[0, \boldsymbol{\Omega}\right]",
    "P_L = -latch_point": r"\mathbf{P}_L = -\mathbf{c}_L",
    "J Omega_dot = b": r"\mathbf{J} \cdot \dot{\boldsymbol{\Omega}} = \mathbf{b}",
    "J Omega = b": r"\mathbf{J} \cdot \boldsymbol{\Omega} = \mathbf{b}",
    "kg m^2/s": r"kg m$^{2}$/s",
    "L_k x F_k": r"\mathbf{L}_k \times \mathbf{F}_k",
    "rate of nu": r"\dot{\boldsymbol{\nu}}",
    "q''": r"\ddot{\mathbf{q}}'",
    "->": r"\to",
}
_ASCII_MATH = re.compile("|".join(re.escape(k) for k in sorted(ASCII_MATH, key=len, reverse=True)))


def describe(text: str, known: dict[str, str]) -> str:
    """A description as LaTeX text: the formulas of :data:`ASCII_MATH` and
    derive names (``Omega0``, ``mu_r``), ``X_y``, ``x^2`` become math,
    everything else is escaped."""
    parts, pos = [], 0
    for m in _ASCII_MATH.finditer(text):
        parts.append(_describe_words(text[pos : m.start()], known))
        tex = ASCII_MATH[m.group(0)]
        parts.append(tex if "$" in tex else f"${tex}$")
        pos = m.end()
    parts.append(_describe_words(text[pos:], known))
    return "".join(parts)


def _describe_words(text: str, known: dict[str, str]) -> str:
    out = []
    for m in re.finditer(
        r"[A-Za-z][A-Za-z0-9_]*(?:\^[A-Za-z0-9]+)?|\^[A-Za-z0-9]+|[^A-Za-z^]+|\^", text
    ):
        word = m.group(0)
        if word.startswith("^") and len(word) > 1:
            out.append(f"$^{{{word[1:]}}}$")
            continue
        if word in known:
            out.append(f"${known[word]}$")
            continue
        base, _, power = word.partition("^")
        if power and base.isalpha():
            out.append(f"{escape_text(base)}$^{{{power}}}$")
            continue
        if power:  # C_T^T: the base as a word of its own, then the power
            head = _describe_words(base, known)
            out.append(
                head[:-1] + f"^{{{power}}}$" if head.endswith("$") else f"{head}$^{{{power}}}$"
            )
            continue
        sub = re.fullmatch(r"([A-Za-z]+)_([A-Za-z0-9]+)", word)
        if sub:
            head = "\\" + sub.group(1) if sub.group(1) in _GREEK else sub.group(1)
            out.append(
                f"${head}_{{{sub.group(2)}}}$"
                if len(sub.group(1)) == 1 or sub.group(1) in _GREEK
                else escape_text(word)
            )
            continue
        out.append(escape_text(word))
    return "".join(out)


def sentence(text: str) -> str:
    text = text.strip()
    return (text[:1].upper() + text[1:]) if text else text


class Juxtapose(sp.Expr):
    r"""Factors printed side by side in the given order, as the paper writes
    ``m(1+\epsilon)^{-1}(a^2 + b^2)``; its value is their product."""

    is_commutative = True

    def __new__(cls, *factors):
        return sp.Expr.__new__(cls, *[sp.sympify(f) for f in factors])

    def doit(self, **hints):
        return sp.Mul(*[plain(f) for f in self.args])

    def could_extract_minus_sign(self) -> bool:
        first = self.args[0]
        return bool(first.is_number and first < 0)

    def __neg__(self):
        first, rest = self.args[0], list(self.args[1:])
        if first.is_number:
            return Juxtapose(*([-first] if -first != 1 else []), *rest) if rest else -first
        return Juxtapose(-1, *self.args)

    def _latex(self, printer) -> str:
        parts = []
        for n, f in enumerate(self.args):
            if n == 0 and f == -1:
                parts.append("-")
                continue
            tex = printer._print(f)
            if f.is_Add:
                tex = r"\left(" + tex + r"\right)"
            parts.append(tex)
        return " ".join(parts)


class Inverse(sp.Expr):
    r"""``(x)^{-1}``, the paper's ``(1+\epsilon)^{-1}``."""

    is_commutative = True

    def doit(self, **hints):
        return 1 / plain(self.args[0])

    def _latex(self, printer) -> str:
        return r"\left(" + printer._print(self.args[0]) + r"\right)^{-1}"


class Bracket(sp.Expr):
    r"""A square-bracketed group, the paper's ``[U_0 + \epsilon u_0\cos\delta_0]``."""

    is_commutative = True

    def doit(self, **hints):
        return plain(self.args[0])

    def _latex(self, printer) -> str:
        return r"\left[" + printer._print(self.args[0]) + r"\right]"


class Paren(sp.Expr):
    r"""A sum kept together in parentheses, the paper's ``b(\Omega_0 - \mu_0)``."""

    is_commutative = True

    def doit(self, **hints):
        return plain(self.args[0])

    def _latex(self, printer) -> str:
        return r"\left(" + printer._print(self.args[0]) + r"\right)"


class Terms(sp.Expr):
    r"""A sum printed in the given order, the paper's ``i_0\mu_0 + H_0^c``."""

    is_commutative = True

    def doit(self, **hints):
        return sp.Add(*[plain(t) for t in self.args])

    def _latex(self, printer) -> str:
        out = ""
        for n, t in enumerate(self.args):
            neg = t.could_extract_minus_sign()
            body = printer._print(-t if neg else t)
            out += ("- " if neg else ("" if n == 0 else "+ ")) + body + " "
        return out.strip()


def plain(expr):
    """The ordinary sympy value of an arranged expression."""
    expr = sp.sympify(expr)
    if isinstance(expr, sp.MatrixBase):
        return expr.applyfunc(plain)
    if not expr.atoms(Juxtapose, Inverse, Bracket, Paren, Terms):
        return expr
    return expr.doit(deep=True)
