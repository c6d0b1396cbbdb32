"""Print a :class:`~derive.closed_form.ClosedForm` as Python source that builds
a ``casadi.SX`` Function.

The output is deterministic: ports in their declared order, blocks in
dependency order, sympy's canonical term order, and CSE temporaries numbered
by one counter across the whole file.  The generated module needs casadi only.
"""

from __future__ import annotations

import sympy as sp
from sympy.printing.str import StrPrinter

from derive.closed_form import ClosedForm, Port
from derive.emit.ports import port_row

_FUNCTIONS = {
    "sin": "ca.sin",
    "cos": "ca.cos",
    "tan": "ca.tan",
    "asin": "ca.asin",
    "acos": "ca.acos",
    "atan": "ca.atan",
    "atan2": "ca.atan2",
    "exp": "ca.exp",
    "log": "ca.log",
    "Abs": "ca.fabs",
    "sign": "ca.sign",
    "log1p": "ca.log1p",
}


class CasadiPrinter(StrPrinter):
    """sympy -> casadi expression text (python operators on SX)."""

    def _print_Function(self, expr: sp.Function) -> str:
        name = type(expr).__name__
        if name not in _FUNCTIONS:
            raise NotImplementedError(f"no casadi translation for {name}")
        return f"{_FUNCTIONS[name]}({', '.join(self._print(a) for a in expr.args)})"

    _print_Abs = _print_Function

    def _print_Pow(self, expr: sp.Pow, rational: bool = False) -> str:
        base, exp = expr.args
        if exp == sp.Rational(1, 2):
            return f"ca.sqrt({self._print(base)})"
        if exp == -sp.Rational(1, 2):
            return f"1/ca.sqrt({self._print(base)})"
        return super()._print_Pow(expr, rational)

    def _print_Rational(self, expr: sp.Rational) -> str:
        return f"({expr.p}/{expr.q})"

    def _print_Mul(self, expr: sp.Mul) -> str:
        # StrPrinter writes ``x/2``, a division per evaluation; a rational
        # coefficient is printed as a (folded) constant factor instead.
        coeff, rest = expr.as_coeff_Mul()
        if isinstance(coeff, sp.Rational) and coeff.q != 1 and rest != 1:
            sign = "-" if coeff < 0 else ""
            return f"{sign}{float(abs(coeff))!r}*{self.parenthesize(rest, 50)}"
        return super()._print_Mul(expr)

    def _print_Add(self, expr: sp.Add, order=None) -> str:
        # sympy distributes a rational factor over a sum (1/2 (a + b) becomes
        # a/2 + b/2); when every term carries the same one, print it once.
        content, rest = expr.as_content_primitive()
        if (
            content not in (1, -1)
            and rest.is_Add
            and all(abs(t.as_coeff_Mul()[0]) == 1 for t in rest.args)
        ):
            sign = "-" if content < 0 else ""
            return f"{sign}{float(abs(content))!r}*({super()._print_Add(rest, order)})"
        return super()._print_Add(expr, order)

    def _print_Pi(self, expr: sp.Expr) -> str:
        return "ca.pi"

    def _print_Piecewise(self, expr: sp.Piecewise) -> str:
        # if_else selects values (the branch not taken may be NaN there, as
        # arccos beyond 1): a Piecewise with a final True branch, nested.
        *pieces, (last, cond) = expr.args
        if cond != sp.true:
            raise NotImplementedError("a Piecewise needs a final True branch")
        text = self._print(last)
        for value, cond in reversed(pieces):
            text = f"ca.if_else({self._print(cond)}, {self._print(value)}, {text})"
        return text


def _is_copy(expr: sp.Expr) -> bool:
    """A number, a symbol, or a number times a symbol."""
    if expr.is_Number or expr.is_Symbol:
        return True
    return bool(
        expr.is_Mul and len(expr.args) == 2 and expr.args[0].is_Number and expr.args[1].is_Symbol
    )


def _print(expr: sp.Expr) -> str:
    return CasadiPrinter({"order": None}).doprint(expr)


def _element(expr: sp.Expr) -> str:
    text = _print(expr)
    return f"ca.SX({text})" if expr.is_number else text


def _port_tuple(function: str, p: Port) -> str:
    return f"    {port_row(function, p)!r},"


def emit_function_source(cf: ClosedForm) -> str:
    """The generated module's full text."""
    counter = sp.numbered_symbols("cse")
    body: list[str] = []

    def stage(pairs: list[tuple[str, sp.Expr]]) -> None:
        if not pairs:
            return
        reps, reduced = sp.cse([v for _, v in pairs], symbols=counter, order="canonical")
        # x*(1/d) is two operations where x/d is one: keep reciprocals inline.
        recip = {sym: val for sym, val in reps if val.is_Pow and val.exp == -1}
        reps = [(sym, val.xreplace(recip)) for sym, val in reps if sym not in recip]
        reduced = [r.xreplace(recip) for r in reduced]
        for sym, val in reps:
            body.append(f"    {sym} = {_print(val)}")
        for (target, _), val in zip(pairs, reduced, strict=True):
            body.append(f"    {target} = {_element(val)}")

    for p in cf.inputs:
        seen: set[sp.Symbol] = set()
        for k, e in enumerate(p.flat()):
            if isinstance(e, sp.Symbol) and e not in seen:
                seen.add(e)
                if str(e) != p.name:  # a scalar port is its own symbol
                    body.append(f"    {e} = {p.name}[{k}]")
    # A block entry that is only a copy or a signed copy of a symbol (P = -c_M,
    # p = -rho', a named matrix equal to an input) is substituted into what
    # follows instead of being assigned: sympy then folds the signs, so the
    # emitted graph has no negations that only undo each other.
    inline: dict[sp.Symbol, sp.Expr] = {}
    for blk in cf.emitted_blocks:
        header = f"    # {blk.name}: {blk.description}" + (f", Eq. ({blk.tag})" if blk.tag else "")
        pairs = [(sym, val.xreplace(inline)) for sym, val in blk.pairs()]
        kept = []
        for sym, val in pairs:
            if _is_copy(val):
                inline[sym] = val
            else:
                kept.append((str(sym), val))
        body.append(header if kept else f"{header} (substituted below)")
        stage(kept)
    body.append("    # outputs")
    out_names: list[str] = []
    for p in cf.emitted_outputs:
        flat = [e.xreplace(inline) for e in p.flat()]
        targets = [f"_{p.name}_{k}" for k in range(len(flat))]
        stage(list(zip(targets, flat, strict=True)))
        body.append(f"    _{p.name} = ca.vertcat({', '.join(targets)})")
        out_names.append(f"_{p.name}")

    ins = ", ".join(p.name for p in cf.inputs)
    sym_lines = [f"    {p.name} = ca.SX.sym({p.name!r}, {p.size})" for p in cf.inputs]
    lines = [
        f"# Generated by {cf.module} through derive.emit -- do not edit.",
        "# Regenerate with `make regenerate-equations`.",
        f'"""{cf.summary}.',
        "",
        "Matrix ports are flattened row-major.  INPUTS/OUTPUTS rows are (name, logical shape,",
        "description, SI unit, frame); see derive.emit.ports.",
        '"""',
        "",
        "import casadi as ca",
        "",
        f"NAME = {cf.name!r}",
        "INPUTS = (",
        *[_port_tuple(cf.name, p) for p in cf.inputs],
        ")",
        "OUTPUTS = (",
        *[_port_tuple(cf.name, p) for p in cf.outputs],
        ")",
        "",
        "",
        "def build() -> ca.Function:",
        f'    """Build the casadi.SX Function {cf.name!r}."""',
        *sym_lines,
        *body,
        "    return ca.Function(",
        "        NAME,",
        f"        [{ins}],",
        f"        [{', '.join(out_names)}],",
        "        [p[0] for p in INPUTS],",
        "        [p[0] for p in OUTPUTS],",
        '        {"cse": True},',
        "    )",
        "",
    ]
    return "\n".join(lines)
