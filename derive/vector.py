"""A small vector algebra that both evaluates and prints: the paper's notation.

The paper states its governing equations in vector form (Eqs. 1-4, 11-22,
23-33): ``x`` for cross products, ``I . Omega`` for an inertia applied to a
rate, ``C i C^T`` for an inertia turned into main axes.  A :class:`Vec` is such
an expression over named vectors and tensors (:func:`named`): its
:meth:`~Vec.value` is the sympy matrix of its components (main axes), its
:meth:`~Vec.latex` the paper's notation.  :mod:`derive.governing` assembles
the governing equations with it, and each is checked equal to the component
form that the derivation assembled (:attr:`ClosedForm.equations`) and to the
named intermediates (:attr:`ClosedForm.blocks`) before it is printed; the
round trip (:mod:`derive.emit.vector_parse`) reads the printed text back.

Printing conventions (the reader relies on them): a product is read left to
right, so ``M \\mathbf{P} \\times \\mathbf{U}_0`` is ``(M P) x U_0``; a sum
that is a factor is parenthesised; ``\\cdot`` is a contraction (tensor on
vector, vector on vector); juxtaposition of two matrices (``\\mathbf{C} \\,
\\mathbf{i} \\, \\mathbf{C}^{T}``, ``\\mathbf{q} \\, \\mathbf{q}^{T}``) their
matrix product.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import sympy as sp

#: The printer for scalar coefficients: ``sympy expression -> LaTeX``.
ScalarPrinter = Callable[[sp.Expr], str]


@dataclass(frozen=True)
class Vec:
    """A vector (3x1), tensor (3x3) or scalar expression in the paper's notation."""

    op: str  # named, scalar, add, scale, cross, dot, matmul, T, norm2, skew
    args: tuple

    # ---- construction
    def __add__(self, other: Vec) -> Vec:
        return Vec("add", (*_terms(self), *_terms(other)))

    def __sub__(self, other: Vec) -> Vec:
        return self + (-other)

    def __neg__(self) -> Vec:
        return Vec("scale", (sp.Integer(-1), self))

    def __rmul__(self, scalar) -> Vec:
        return Vec("scale", (sp.sympify(scalar), self))

    def __mul__(self, other: Vec) -> Vec:
        """A scalar-valued expression (``q . q``) times a vector or tensor."""
        return Vec("scale", (self, other))

    def cross(self, other: Vec) -> Vec:
        return Vec("cross", (self, other))

    def dot(self, other: Vec) -> Vec:
        """``A . b``: a tensor applied to a vector, or a scalar product."""
        return Vec("dot", (self, other))

    def times(self, other: Vec) -> Vec:
        """Matrix product written by juxtaposition (``C i C^T``, ``q q^T``)."""
        return Vec("matmul", (self, other))

    @property
    def T(self) -> Vec:  # noqa: N802 (the paper's transpose)
        return Vec("T", (self,))

    def norm2(self) -> Vec:
        return Vec("norm2", (self,))

    # ---- value
    def value(self):
        """Components in main axes: a sympy Matrix, or a scalar expression."""
        op, a = self.op, self.args
        if op == "named":
            return a[1]
        if op == "scalar":
            return a[0]
        if op == "add":
            out = a[0].value()
            for t in a[1:]:
                out = out + t.value()
            return out
        if op == "scale":
            c = a[0].value() if isinstance(a[0], Vec) else a[0]
            return c * a[1].value()
        if op == "cross":
            return sp.Matrix(a[0].value()).cross(sp.Matrix(a[1].value()))
        if op == "dot":
            x, y = a[0].value(), a[1].value()
            if x.shape == (3, 1) and y.shape == (3, 1):
                return x.dot(y)
            if x.shape == (3, 1):
                x = x.T  # a vector contracting a tensor from the left
            out = x * y
            return out[0] if out.shape == (1, 1) else out
        if op == "matmul":
            return a[0].value() * a[1].value()
        if op == "T":
            return a[0].value().T
        if op == "norm2":
            v = a[0].value()
            return v.dot(v)
        if op == "skew":
            v = a[0].value()
            return sp.Matrix([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
        raise ValueError(op)

    # ---- printing
    def latex(self, scalar: ScalarPrinter) -> str:
        op, a = self.op, self.args
        if op == "named":
            return a[0]
        if op == "scalar":
            return scalar(a[0])
        if op == "add":
            out = ""
            for n, t in enumerate(a):
                neg, body = t._split_sign()
                tex = body.latex(scalar)
                out += ("- " if neg else ("" if n == 0 else "+ ")) + tex + " "
            return out.strip()
        if op == "scale":
            c, v = a
            body = v._factor(scalar, left=True)
            if isinstance(c, Vec):
                c_tex = c.latex(scalar)
                if c.op not in ("named", "scalar", "norm2"):
                    c_tex = r"\left(" + c_tex + r"\right)"
                return c_tex + " " + body
            if c == -1:
                return "- " + body
            c_tex = scalar(c)
            if isinstance(c, sp.Add):
                c_tex = r"\left(" + c_tex + r"\right)"
            return c_tex + " " + body
        if op in ("cross", "dot", "matmul"):
            sym = {"cross": r" \times ", "dot": r" \cdot ", "matmul": r" \, "}[op]
            left = a[0]._factor(scalar, left=True)
            return left + sym + a[1]._factor(scalar)
        if op == "T":
            return a[0]._factor(scalar) + "^{T}"
        if op == "norm2":
            return r"\left|" + a[0].latex(scalar) + r"\right|^{2}"
        if op == "skew":
            return r"\left[" + a[0].latex(scalar) + r"\right]_{\times}"
        raise ValueError(op)

    def _split_sign(self) -> tuple[bool, Vec]:
        c = self.args[0] if self.op == "scale" else None
        if c is not None and not isinstance(c, Vec) and c.could_extract_minus_sign():
            c = -self.args[0]
            return True, (self.args[1] if c == 1 else Vec("scale", (c, self.args[1])))
        return False, self

    def _factor(self, scalar: ScalarPrinter, left: bool = False) -> str:
        """As an operand of a product: sums and (on the right) products in
        parentheses, since products are read left to right."""
        tex = self.latex(scalar)
        if self.op == "add" or (not left and self.op in ("cross", "dot", "matmul", "scale")):
            return r"\left(" + tex + r"\right)"
        return tex


def _terms(v: Vec) -> tuple[Vec, ...]:
    return v.args if v.op == "add" else (v,)


def named(latex: str, value: sp.Matrix) -> Vec:
    """A named vector or tensor: bold ``latex``, components ``value``."""
    return Vec("named", (latex, sp.Matrix(value)))


def scalar(expr) -> Vec:
    return Vec("scalar", (sp.sympify(expr),))


#: The unit tensor, bold 1.
EYE = named(r"\mathbf{1}", sp.eye(3))


@dataclass(frozen=True)
class VecEquation:
    """A governing equation in vector form, ``lhs = rhs``, the paper's number."""

    tag: str
    lhs: Vec
    rhs: Vec
    description: str


def named_spellings(*exprs: Vec) -> dict[str, sp.Matrix]:
    """Every named vector or tensor in ``exprs``: spelling -> components."""
    out: dict[str, sp.Matrix] = {}

    def walk(v) -> None:
        if not isinstance(v, Vec):
            return
        if v.op == "named":
            out.setdefault(v.args[0], v.args[1])
            return
        for x in v.args:
            walk(x)

    for e in exprs:
        walk(e)
    return out


def chunks(v: Vec, scalar: ScalarPrinter) -> list[str]:
    """``v`` as LaTeX pieces that may each start a line: the terms of a sum."""
    if v.op != "add":
        return [v.latex(scalar)]
    out = []
    for n, t in enumerate(v.args):
        neg, body = t._split_sign()
        out.append(("- " if neg else ("" if n == 0 else "+ ")) + body.latex(scalar))
    return out
