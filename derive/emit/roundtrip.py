"""Round trip: every display row of a fragment, read back, equals its source.

A fragment is only as good as its text.  :func:`check_fragment` splits the
*text* of a fragment into its display rows (continuation lines joined), reads
each back with sympy's LaTeX parser (``lark`` backend, :func:`parse_back`) and
compares it numerically with the expression the row was printed from
(:attr:`Fragment.rows`), at several seeded random points: the relative
difference must stay below :data:`RTOL`.  A relation row (``& lhs = rhs``, a
governing equation) compares each side with its source, and, for the named
quantities of the examples, the two sides with each other.  Vector rows
(:mod:`derive.governing`: ``\\times``, ``\\mathbf{I}\\,\\boldsymbol{\\Omega}``)
are read by :func:`derive.emit.vector_parse.parse_vector`, whose scalar
factors go through the same sympy parser, and compared entry by entry with the
component form.

``make regenerate-equations`` runs it on every fragment before writing it
(:func:`derive.emit.latex.emit_latex` raises :class:`RoundTripError`); the
tests run it on the committed files.
"""

from __future__ import annotations

import hashlib
import os
import random
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import sympy as sp

from derive.emit.layout import Exported, Fragment
from derive.emit.parallel import forked_map

#: Largest relative difference between a display read back and its source.
RTOL = 1e-12
#: Random points per row.
POINTS = 3

# --------------------------------------------------------------------------
# Reading back (round trip)

_SIZING = re.compile(r"\\(?:left|right|bigl|bigr|Bigl|Bigr|biggl|biggr)(?![A-Za-z])")
_LAYOUT = re.compile(r"\\tag\*?\{[^{}]*\}|\\notag|\\nonumber|\\quad|\\qquad|\\\\|&")
_FUNC = re.compile(r"\\(?:sin|cos|tan|arcsin|arccos|arctan|sinh|cosh|tanh|exp|log|ln)(?![A-Za-z])")
#: Juxtaposition: an operand's end, white space, an operand's start.
_JUXTAPOSED = re.compile(
    r"(?<=[})\d])\s+(?=Z_\{|\(|\{|\d|\\(?:frac|sqrt|sin|cos|tan|arcsin|arccos|arctan|exp|log|ln)"
    r"(?![A-Za-z]))"
)


def _alias(n: int) -> str:
    letters = "abcfghkmnpqrsuvwxyz"
    word = ""
    n += len(letters)  # at least two letters
    while n:
        n, r = divmod(n, len(letters))
        word = letters[r] + word
    return f"Z_{{{word}}}"


def _alias_number(spelling: str) -> int:
    return int(hashlib.sha256(spelling.encode()).hexdigest()[:12], 16) % 19**5


def _group_end(text: str, start: int) -> int:
    """Index just past the brace group that opens at ``text[start]``."""
    depth = 0
    for k in range(start, len(text)):
        depth += {"{": 1, "}": -1}.get(text[k], 0)
        if depth == 0:
            return k + 1
    raise ValueError(f"unbalanced braces in {text!r}")


def _brace_functions(text: str) -> str:
    """``\\sin{(x)}`` -> ``{\\sin{(x)}}``: the argument cannot swallow what follows."""
    out, pos = [], 0
    while (m := _FUNC.search(text, pos)) is not None:
        k = m.end()
        if text.startswith("^", k):
            k = _group_end(text, k + 1) if text[k + 1] == "{" else k + 2
        if k >= len(text) or text[k] != "{":
            raise ValueError(f"function without a braced argument in {text!r}")
        end = _group_end(text, k)
        inner = _brace_functions(text[k + 1 : end - 1])
        out.append(text[pos : m.start()] + "{" + text[m.start() : k] + "{" + inner + "}}")
        pos = end
    out.append(text[pos:])
    return "".join(out)


def _vector_parts(text: str) -> list[str] | None:
    """The components of ``[a,\\; b]``, or None if ``text`` is not such a list."""
    if not (text.startswith("[") and text.endswith("]")):
        return None
    depth, parts, start = 0, [], 1
    for k, ch in enumerate(text):
        if ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
            if depth == 0 and k != len(text) - 1:
                return None  # "[a] b" is a product, not a list
        elif ch == "," and depth == 1:
            parts.append(text[start:k])
            start = k + 1
    parts.append(text[start:-1])
    parts = [re.sub(r"^\\;", "", x.strip()).strip() for x in parts]
    return parts if len(parts) > 1 else None


def _resolve(tree) -> sp.Basic:
    """An unambiguous parse, or the common value of equal alternatives."""
    if isinstance(tree, sp.Basic):
        return tree
    alternatives = getattr(tree, "children", None) or []
    values = [a for a in alternatives if isinstance(a, sp.Basic)]
    if values and len(values) == len(alternatives):
        first = values[0]
        if all(sp.simplify(first - v) == 0 for v in values[1:]):
            return first
    raise ValueError(f"ambiguous parse: {tree}")


_INNERMOST = re.compile(r"\(([^()]*)\)")
_PARSED: dict[str, sp.Basic] = {}


def cache_dir() -> Path | None:
    """Where parses are kept between runs: ``$DOCKING_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/docking``, else ``~/.cache/docking`` (``latex-parse/``);
    ``DOCKING_LATEX_PARSE_CACHE=0`` turns it off."""
    if os.environ.get("DOCKING_LATEX_PARSE_CACHE", "1") == "0":
        return None
    env = os.environ.get("DOCKING_CACHE_DIR")
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(env) if env else (Path(xdg) if xdg else Path.home() / ".cache") / "docking"
    return base / "latex-parse"


def _parse_once(text: str) -> sp.Basic:
    """sympy's lark parser, memoised by text: in the process (a group repeats
    across rows) and on disk (sympy's output for exactly this input and sympy
    version, so that an unchanged fragment is not parsed again on the next
    regeneration; the Earley parser takes about 2 ms a character)."""
    text = " ".join(text.split())
    if text in _PARSED:
        return _PARSED[text]
    root = cache_dir()
    key = hashlib.sha256(f"{sp.__version__}\0{text}".encode()).hexdigest()
    path = root / key[:2] / key if root else None
    if path is not None and path.is_file():
        try:
            value = sp.sympify(path.read_text(encoding="utf-8"))
        except (sp.SympifyError, SyntaxError, TypeError, ValueError):
            value = None
        if value is not None:
            _PARSED[text] = value
            return value
    from sympy.parsing.latex import parse_latex

    value = _resolve(parse_latex(text, backend="lark"))
    _PARSED[text] = value
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(sp.srepr(value), encoding="utf-8")
            tmp.replace(path)
        except OSError:
            pass  # a read-only cache only costs time
    return value


def parse_grouped(text: str) -> sp.Basic:
    """Parse ``text`` with sympy's lark parser, innermost parenthesised group
    first.

    A parenthesised group is one operand whatever surrounds it, so each is read
    on its own (memoised: the same group recurs in many rows, and the Earley
    parser's cost grows with the length of its input) and stands in the
    enclosing text as a fresh symbol, replaced by its value afterwards.  What
    the parser sees is still the printed grouping; only repeated work goes.
    """
    groups: dict[sp.Symbol, sp.Basic] = {}
    while (m := _INNERMOST.search(text)) is not None:
        value = _parse_once(m.group(1))
        name = _alias(len(groups)).replace("Z", "Y")
        groups[sp.Symbol(name)] = value
        text = text[: m.start()] + " " + name + " " + text[m.end() :]
    expr = _parse_once(text)
    for sym in reversed(list(groups)):
        expr = expr.xreplace({sym: groups[sym]})
    return expr


def parse_back(tex: str, names: dict[sp.Symbol, str]) -> sp.Expr | sp.Equality:
    """Parse exported LaTeX with sympy's ``lark`` LaTeX parser.

    sympy's parser reads a subset of LaTeX, so purely lexical steps come
    first; none changes the mathematics the text shows:

    - layout (``&``, ``\\\\``, ``\\quad``, ``\\tag``) and delimiter sizing
      (``\\left``, ``\\bigl``, ...) are dropped, square brackets become round;
    - each printed symbol spelling in ``names`` (longest first, as a whole
      token) becomes a plain parser symbol, mapped back to the source symbol
      afterwards (the parser knows no ``\\Omega``, ``I_{12}`` or ``^{\\mathrm{c}}``);
    - juxtaposition, which means multiplication, is written ``\\cdot``, and a
      function application is braced, so that the parser need not guess where
      a product or an argument ends.

    Grouping, signs, fractions, powers and function arguments are read as
    printed, so a dropped parenthesis or a lost term shows up as a mismatch.
    """

    text = _SIZING.sub("", _LAYOUT.sub(" ", tex)).strip()
    parts = _vector_parts(text)
    if parts is not None:  # the paper's [A_1, A_2]
        return sp.Matrix([parse_back(x, names) for x in parts])
    text = text.replace("[", "(").replace("]", ")")
    back: dict[sp.Symbol, sp.Symbol] = {}
    spellings = sorted(names.items(), key=lambda kv: (-len(kv[1]), kv[1]))
    seen: dict[str, sp.Symbol] = {}
    taken: dict[int, str] = {}
    for sym, spelling in spellings:
        if spelling in seen and seen[spelling] != sym:
            raise ValueError(f"two symbols print as {spelling!r}: {seen[spelling]}, {sym}")
        seen[spelling] = sym
        # The alias depends on the spelling alone, not on which other names
        # are in scope: a row reads the same text (and finds the same cached
        # parse) in a fragment and in a section of it.
        k = _alias_number(spelling)
        while taken.get(k, spelling) != spelling:
            k += 1
        taken[k] = spelling
        # A letter-free marker first, so that later (shorter) spellings cannot
        # match inside an alias.
        pattern = r"(?<![A-Za-z\\])" + re.escape(spelling) + r"(?![A-Za-z0-9_'])"
        text = re.sub(pattern, lambda _m, k=k: f" @{k}@ ", text)
        back[sp.Symbol(_alias(k))] = sym
    text = re.sub(r"@(\d+)@", lambda m: _alias(int(m.group(1))), text)
    text = _brace_functions(text)
    text = _JUXTAPOSED.sub(r" \\cdot ", text)
    expr = parse_grouped(text)
    stray = {s for s in expr.free_symbols if s not in back}
    if stray:
        raise ValueError(f"symbols not produced by the printer: {sorted(map(str, stray))}")
    if expr.atoms(sp.core.function.AppliedUndef):
        raise ValueError(f"an undefined function was parsed in {tex!r}")
    return expr.xreplace(back)


# --------------------------------------------------------------------------
# Checking a fragment

ALIGN = re.compile(r"\\begin\{(align\*?)\}\n(.*?)\n\\end\{\1\}", re.S)
#: A display's number: ``\tag{N}``, or ``\tag*{cf.~(N)}`` for a later display
#: under the same paper number (:func:`derive.emit.layout.cf_tag`); group 1 or 2 is N.
TAG = re.compile(r" \\tag(?:\{([^{}]*)\}|\*\{cf\.~\(([^{}]*)\)\})$")


def rows_in(text: str) -> list[tuple[str, str]]:
    """(tag, row) for every display row of fragment text, continuations joined."""
    rows: list[list[str]] = []
    for _, body in ALIGN.findall(text):
        for line in body.split(" \\\\\n"):
            m = TAG.search(line)
            tag = (m.group(1) or m.group(2)) if m else ""
            line = TAG.sub("", line).removesuffix(r" \notag")
            if line.startswith("&\\quad ") and rows:
                rows[-1][1] += " " + line
            else:
                rows.append([tag, line])
    return [(tag, row) for tag, row in rows]


class RoundTripError(AssertionError):
    """A display that does not read back as what it was printed from."""


@dataclass(frozen=True)
class Mismatch:
    file: str
    tag: str
    row: str
    shown: complex | str
    derived: complex | str

    def __str__(self) -> str:
        where = f"Eq. ({self.tag})" if self.tag else "untagged display"
        row = self.row if len(self.row) < 160 else self.row[:157] + "..."
        return f"{self.file}, {where}: read back {self.shown}, derived {self.derived}\n    {row}"


def value_of(expr, values: dict):
    """Named symbols of the text (the examples' Omega_0, epsilon, I_T^c, ...)
    replaced by the derived expressions they stand for."""
    for _ in range(4):
        new = expr.xreplace(values)
        if new == expr:
            break
        expr = new
    return expr


def _points(exprs: Sequence, rng: random.Random, domain) -> list[dict]:
    free = sorted(set().union(*(sp.sympify(e).free_symbols for e in exprs)), key=str)
    out = []
    for _ in range(POINTS):
        point = {s: sp.Float(rng.uniform(0.5, 2.0), 30) for s in free}
        if domain is not None:
            var, interval = domain
            lo, hi = (
                sp.N(sp.sympify(x).xreplace(point), 30) for x in (interval.start, interval.end)
            )
            point[var] = lo + (hi - lo) * sp.Float(rng.uniform(0.1, 0.9), 30)
        out.append(point)
    return out


def _number(expr, point) -> complex:
    return complex(sp.N(sp.sympify(expr).xreplace(point), 30))


def _close(a: complex, b: complex) -> bool:
    return abs(a - b) <= RTOL * max(abs(a), abs(b), 1e-300)


def compare(shown, derived, rng: random.Random, domain=None) -> tuple[complex, complex] | None:
    """None if ``shown`` and ``derived`` agree at :data:`POINTS` random points
    (entrywise for matrices); else the first pair of values that differ."""
    if isinstance(shown, sp.MatrixBase) or isinstance(derived, sp.MatrixBase):
        shown, derived = sp.Matrix(shown), sp.Matrix(derived)
        if shown.shape != derived.shape:
            return (complex("nan"), complex("nan"))
        pairs = list(zip(shown, derived, strict=True))
    else:
        pairs = [(shown, derived)]
    for point in _points([e for pair in pairs for e in pair], rng, domain):
        for a, b in pairs:
            va, vb = _number(a, point), _number(b, point)
            if not _close(va, vb):
                return va, vb
    return None


def _fmt(z: complex) -> str:
    return f"{z.real:.15g}" if z.imag == 0 else f"{z:.15g}"


def check_row(file: str, tex: str, row: Exported, frag: Fragment, rng) -> list[Mismatch]:
    """The mismatches of one row (empty if it round-trips)."""
    names, values = frag.scope(row)

    def miss(shown, derived) -> Mismatch:
        return Mismatch(file, row.tag, tex, shown, derived)

    try:
        if row.blocks is not None:
            from derive.closed_form import expand_blocks
            from derive.emit.vector_parse import parse_vector

            def full(x):
                x = sp.Matrix(x) if isinstance(x, sp.MatrixBase) else sp.sympify(x)
                return expand_blocks(x, row.blocks)

            if row.lhs is None:
                got = parse_vector(tex.split("&=", 1)[1], names, frag.vectors)
                pairs = [(full(got), full(row.rhs))]
            else:
                got = parse_vector(tex, names, frag.vectors)
                if not isinstance(got, tuple):
                    return [miss("not an equation", "an equation")]
                pairs = [(full(got[0] - got[1]), full(row.lhs - row.rhs))]
        elif row.lhs is None:
            _, rhs = tex.split("&=", 1)
            got = parse_back(rhs, names)
            pairs = [(value_of(got, values), row.rhs)]
        else:
            got = parse_back(tex, names)
            if not isinstance(got, sp.Equality):
                return [miss("not an equation", "an equation")]
            pairs = [(got.lhs, row.lhs), (got.rhs, row.rhs)]
            if values:
                pairs.append((value_of(got.lhs, values), value_of(got.rhs, values)))
    except Exception as exc:  # a display the parser cannot read fails the check
        return [miss(f"unreadable ({type(exc).__name__}: {exc})", "an expression")]
    out = []
    for shown, derived in pairs:
        bad = compare(shown, derived, rng, row.domain)
        if bad is not None:
            out.append(miss(_fmt(bad[0]), _fmt(bad[1])))
            break
    return out


def check_fragment(file: str, text: str, frag: Fragment, seed: int = 11) -> list[Mismatch]:
    """Every mismatch between the display rows of ``text`` (a fragment as
    written to ``file``) and the expressions ``frag`` printed them from."""
    rows = rows_in(text)
    if [r for _, r in rows] != [r.tex for r in frag.rows]:
        return [Mismatch(file, "", "the text's rows are not the fragment's rows", "", "")]

    def check(k: int) -> list[Mismatch]:
        # A generator per row: the points do not depend on which worker
        # checks the row, or on the rows before it.
        return check_row(file, rows[k][1], frag.rows[k], frag, random.Random(seed * 100_003 + k))

    # Longest rows first (the parse of a row costs about its length).
    order = sorted(range(len(rows)), key=lambda k: (-len(rows[k][1]), k))
    return [m for found in forked_map(check, len(rows), order) for m in found]


def require_round_trip(file: str, text: str, frag: Fragment) -> None:
    """Raise :class:`RoundTripError` naming every display of ``text`` that
    does not read back as what it was printed from."""
    bad = check_fragment(file, text, frag)
    if bad:
        raise RoundTripError(
            f"{len(bad)} display row(s) of {file} do not round-trip:\n"
            + "\n".join(f"  {m}" for m in bad)
        )
