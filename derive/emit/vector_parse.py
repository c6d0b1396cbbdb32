"""Reading a vector display back: the structure by hand, every scalar by sympy.

sympy's LaTeX parser knows no cross product, contraction or bold vector, so a
vector row (:mod:`derive.vector`) is read by a small recursive-descent parser
for what the vector printer writes -- ``+``, ``-``, ``=``, ``\\times``,
``\\cdot``, juxtaposition (``\\,``), parentheses, ``^{T}``, ``|a|^{2}`` and
``[a]_\\times`` -- over the bold vectors and tensors of the fragment (each
replaced by its components) and scalar factors, each of which is read by
:func:`derive.emit.roundtrip.parse_back` (sympy's lark parser).  Products read
left to right, as the printer documents.  The result is a sympy Matrix (or a
scalar), or ``(lhs, rhs)`` for an equation, to be compared numerically with
the components the row was printed from.
"""

from __future__ import annotations

import re

import sympy as sp

_STRUCT = ("@", r"\times", r"\cdot", r"\,", "+", "-", "=", "(", ")", "|<", ">|", "[<", "]x", "^")


def _normalise(tex: str) -> str:
    text = re.sub(r"\\tag\{[^{}]*\}|\\notag|\\nonumber|\\qquad|\\quad|\\\\|&", " ", tex)
    text = text.replace(r"\left|", " |< ").replace(r"\right|", " >| ")
    text = text.replace(r"\left[", " [< ").replace(r"\right]_{\times}", " ]x ")
    text = re.sub(r"\\(?:left|right|bigl|bigr|Bigl|Bigr)(?![A-Za-z])", " ", text)
    return text


def _group(text: str, k: int) -> int:
    """Index just past the brace group opening at text[k]."""
    depth = 0
    for j in range(k, len(text)):
        depth += {"{": 1, "}": -1}.get(text[j], 0)
        if depth == 0:
            return j + 1
    raise ValueError(f"unbalanced braces in {text!r}")


def _tokens(text: str) -> list[tuple[str, str]]:
    out: list[tuple[str, str]] = []
    k, n = 0, len(text)
    scalar = ""

    def flush() -> None:
        nonlocal scalar
        if scalar.strip():
            out.append(("S", scalar.strip()))
        scalar = ""

    while k < n:
        ch = text[k]
        if ch == "{":
            end = _group(text, k)
            scalar += text[k:end]
            k = end
            continue
        if ch.isspace():
            scalar += ch
            k += 1
            continue
        m = re.match(r"@(\d+)@", text[k:])
        if m:
            flush()
            out.append(("V", m.group(1)))
            k += m.end()
            continue
        if ch == "^":
            flush()
            if k + 1 < n and text[k + 1] == "{":
                end = _group(text, k + 1)
                out.append(("^", text[k + 2 : end - 1]))
                k = end
            else:
                out.append(("^", text[k + 1]))
                k += 2
            continue
        for s in _STRUCT[1:]:
            if (
                s != "^"
                and text.startswith(s, k)
                and not (s.startswith("\\") and text[k + len(s) : k + len(s) + 1].isalpha())
            ):
                flush()
                out.append(("O", s))
                k += len(s)
                break
        else:
            if ch == "\\":
                m = re.match(r"\\[A-Za-z]+|\\.", text[k:])
                scalar += m.group(0)
                k += m.end()
            else:
                scalar += ch
                k += 1
    flush()
    return out


class _Reader:
    def __init__(self, toks, vectors: list[sp.Matrix], names):
        self.toks, self.k, self.vectors, self.names = toks, 0, vectors, names

    def peek(self):
        return self.toks[self.k] if self.k < len(self.toks) else ("", "")

    def take(self, kind=None, value=None):
        tok = self.peek()
        if (kind and tok[0] != kind) or (value is not None and tok[1] != value):
            raise ValueError(f"expected {value or kind}, found {tok}")
        self.k += 1
        return tok

    def relation(self):
        lhs = self.sum()
        if self.peek() == ("O", "="):
            self.take()
            rhs = self.sum()
            out = (lhs, rhs)
        else:
            out = lhs
        if self.k != len(self.toks):
            raise ValueError(f"unread input from {self.peek()}")
        return out

    def sum(self):
        total = None
        sign = 1
        if self.peek() in (("O", "+"), ("O", "-")):
            sign = -1 if self.take()[1] == "-" else 1
        while True:
            term = sign * self.product() if sign == -1 else self.product()
            total = term if total is None else total + term
            if self.peek() in (("O", "+"), ("O", "-")):
                sign = -1 if self.take()[1] == "-" else 1
            else:
                return total

    def _starts_factor(self) -> bool:
        kind, value = self.peek()
        return kind in ("V", "S") or (kind == "O" and value in ("(", "|<", "[<"))

    def product(self):
        value = self.postfix()
        while True:
            kind, op = self.peek()
            if kind == "O" and op in (r"\times", r"\cdot", r"\,"):
                self.take()
                value = _apply(op, value, self.postfix())
            elif self._starts_factor():
                value = _apply(r"\,", value, self.postfix())
            else:
                return value

    def postfix(self):
        value = self.atom()
        while self.peek()[0] == "^":
            power = self.take()[1].strip()
            if power == "T":
                value = value.T
            else:
                from derive.emit.roundtrip import parse_back

                value = value ** parse_back(power, self.names)
        return value

    def atom(self):
        from derive.emit.roundtrip import parse_back

        kind, value = self.take()
        if kind == "V":
            return self.vectors[int(value)]
        if kind == "S":
            return parse_back(value, self.names)
        if value == "(":
            inner = self.sum()
            self.take("O", ")")
            return inner
        if value == "|<":
            inner = self.sum()
            self.take("O", ">|")
            if self.take("^")[1].strip() != "2":
                raise ValueError("|a| is printed squared only")
            return sp.Matrix(inner).dot(sp.Matrix(inner))
        if value == "[<":
            v = self.sum()
            self.take("O", "]x")
            return sp.Matrix([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
        raise ValueError(f"unexpected {value!r}")


def _is_matrix(x) -> bool:
    return isinstance(x, sp.MatrixBase)


def _apply(op: str, a, b):
    if not _is_matrix(a) or not _is_matrix(b):
        if op == r"\times":
            raise ValueError("a cross product of a scalar")
        return a * b
    if op == r"\times":
        return sp.Matrix(a).cross(sp.Matrix(b))
    if op == r"\cdot":
        if a.shape == (3, 1) and b.shape == (3, 1):
            return a.dot(b)
        if a.shape == (3, 1):
            a = a.T
    out = a * b
    return out[0] if out.shape == (1, 1) else out


def parse_vector(tex: str, names: dict[sp.Symbol, str], vectors: dict[str, sp.Matrix]):
    """Read a vector row (or its right-hand side) back; see the module doc."""
    text = _normalise(tex)
    table = sorted(vectors.items(), key=lambda kv: (-len(kv[0]), kv[0]))
    values = []
    for n, (spelling, value) in enumerate(table):
        pattern = r"(?<![A-Za-z\\{])" + re.escape(spelling) + r"(?![A-Za-z0-9_'])"
        text = re.sub(pattern, lambda _m, k=n: f" @{k}@ ", text)
        values.append(sp.Matrix(value))
    return _Reader(_tokens(text), values, names).relation()
