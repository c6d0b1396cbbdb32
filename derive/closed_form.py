"""Containers for a derivation and the linear-algebra steps that solve it.

A :class:`ClosedForm` is what every derivation returns and every emitter
consumes: ordered inputs, the governing equations as assembled (for LaTeX),
a chain of named intermediates (:class:`Block`), and the outputs written in
terms of inputs and intermediates.  Keeping the intermediates named (epsilon,
mu_r, the CMC inertia, H0^c, ...) is what keeps the closed forms small: the
solution of a 3x3 system is written with explicit cofactors of a *symbolic*
matrix instead of an expanded nested determinant.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import sympy as sp

from derive.zero import all_zero


@dataclass(frozen=True)
class Port:
    """A named input or output of a derivation.

    ``value`` holds the symbols (inputs) or expressions (outputs).  Matrices are
    flattened row-major when emitted; ``shape`` keeps the logical shape.
    """

    name: str
    value: sp.Matrix
    description: str
    latex: str = ""

    @property
    def shape(self) -> tuple[int, int]:
        return tuple(self.value.shape)  # type: ignore[return-value]

    @property
    def size(self) -> int:
        return self.value.rows * self.value.cols

    def flat(self) -> list[sp.Expr]:
        """Row-major entries (the emitted layout)."""
        return [self.value[j, k] for j in range(self.value.rows) for k in range(self.value.cols)]


@dataclass(frozen=True)
class Block:
    """A named intermediate: fresh symbols standing for a value.

    ``symbols`` and ``value`` have the same shape; symmetric blocks reuse one
    symbol for (j, k) and (k, j).
    """

    name: str
    symbols: sp.Matrix
    value: sp.Matrix
    description: str
    latex: str = ""
    tag: str = ""  # paper equation that defines it, e.g. "15"

    def pairs(self) -> list[tuple[sp.Symbol, sp.Expr]]:
        """Unique (symbol, value) pairs, row-major, first occurrence wins."""
        seen: dict[sp.Symbol, sp.Expr] = {}
        for s, v in zip(self.symbols, self.value, strict=True):
            if isinstance(s, sp.Symbol) and s not in seen:
                seen[s] = v
        return list(seen.items())


@dataclass(frozen=True)
class Equation:
    """A governing equation as assembled, ``lhs = rhs``, with the paper's number."""

    tag: str
    lhs: sp.Matrix | sp.Expr
    rhs: sp.Matrix | sp.Expr
    description: str


@dataclass
class ClosedForm:
    """Everything one emitted function needs, in a fixed order."""

    name: str
    module: str
    summary: str
    inputs: list[Port]
    outputs: list[Port]
    blocks: list[Block] = field(default_factory=list)
    equations: list[Equation] = field(default_factory=list)
    #: The chain emitted for CasADi when it differs from ``blocks`` (the paper's
    #: arrangement, kept for LaTeX and the symbolic tests): a numerically stable
    #: arrangement of the same closed form, proven equal to it by the derivation
    #: (see :func:`ldl_solve`).  The outputs are the same expressions; they refer
    #: to symbols that both chains define.
    numeric_blocks: list[Block] | None = None
    #: Outputs of the numeric arrangement, when they differ (same names and shapes).
    numeric_outputs: list[Port] | None = None

    @property
    def emitted_blocks(self) -> list[Block]:
        """The chain the CasADi printer emits."""
        return self.blocks if self.numeric_blocks is None else self.numeric_blocks

    @property
    def emitted_outputs(self) -> list[Port]:
        """The outputs the CasADi printer emits (same names and shapes as ``outputs``)."""
        if self.numeric_outputs is None:
            return self.outputs
        if [(p.name, p.shape) for p in self.numeric_outputs] != [
            (p.name, p.shape) for p in self.outputs
        ]:
            raise AssertionError(f"{self.name}: numeric outputs differ from the paper's ports")
        return self.numeric_outputs

    def input(self, name: str) -> Port:
        return next(p for p in self.inputs if p.name == name)

    def output(self, name: str) -> Port:
        return next(p for p in self.outputs if p.name == name)

    def block(self, name: str) -> Block:
        return next(b for b in self.blocks if b.name == name)

    def expand(self, expr: sp.Matrix | sp.Expr) -> sp.Matrix | sp.Expr:
        """Substitute every intermediate back, latest first."""
        return expand_blocks(expr, self.blocks)

    def expanded_output(self, name: str) -> sp.Matrix:
        return self.expand(self.output(name).value)


# --------------------------------------------------------------------------
# Linear algebra with named intermediates


def symbol_matrix(name: str, rows: int, cols: int, symmetric: bool = False) -> sp.Matrix:
    """Fresh symbols ``name_jk`` (``name_k`` for a column)."""

    def entry(j: int, k: int) -> sp.Symbol:
        if cols == 1:
            return sp.Symbol(f"{name}_{j + 1}", real=True)
        a, b = sorted((j, k)) if symmetric else (j, k)
        return sp.Symbol(f"{name}_{a + 1}{b + 1}", real=True)

    return sp.Matrix(rows, cols, entry)


def is_scalar_identity(A: sp.Matrix) -> bool:
    """True if A == a*1 for a scalar a (then a solve is a division)."""
    n = A.rows
    off = all(sp.simplify(A[j, k]) == 0 for j in range(n) for k in range(n) if j != k)
    return off and all(sp.simplify(A[j, j] - A[0, 0]) == 0 for j in range(n))


def cofactor_solve(A: sp.Matrix, b: sp.Matrix, det: sp.Expr) -> sp.Matrix:
    """``A^-1 b`` for a 3x3 A by explicit cofactors (no nested determinants)."""
    adj = sp.Matrix(
        3,
        3,
        lambda j, k: (
            A[(k + 1) % 3, (j + 1) % 3] * A[(k + 2) % 3, (j + 2) % 3]
            - A[(k + 1) % 3, (j + 2) % 3] * A[(k + 2) % 3, (j + 1) % 3]
        ),
    )
    return adj * b / det


def det3(A: sp.Matrix) -> sp.Expr:
    """Determinant by expansion along the first row."""
    return (
        A[0, 0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1])
        - A[0, 1] * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
        + A[0, 2] * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0])
    )


def linear_parts(residual: sp.Matrix, unknowns: sp.Matrix) -> tuple[sp.Matrix, sp.Matrix]:
    """Split ``residual = A x - b`` (linear in x) into (A, b), unexpanded.

    Expanding here would multiply out every product of named intermediates and
    bloat later steps; linearity is instead checked exactly at a rational
    point (a non-linear residual would fail it almost surely).
    """
    A = residual.jacobian(unknowns)
    b = -residual.xreplace(dict.fromkeys(unknowns, 0))
    point = {
        sym: sp.Rational(7 + 3 * n, 11 + 5 * n)
        for n, sym in enumerate(sorted(residual.free_symbols, key=str))
    }
    gap = (A * unknowns - b - residual).xreplace(point)
    if any(sp.nsimplify(g) != 0 for g in gap):
        raise ValueError("residual is not linear in the unknowns")
    return A, b


@dataclass(frozen=True)
class BlockSpec:
    """Name, description and typesetting of an intermediate still to be valued."""

    name: str
    description: str
    latex: str = ""
    tag: str = ""
    symmetric: bool = False


def make_block(spec: BlockSpec, value: sp.Matrix) -> Block:
    """A block whose symbol is 0 wherever ``value`` is identically 0.

    Structural zeros (planar bodies, diagonal inertias) then stay zeros in
    every expression that uses the block, so specialised closed forms come
    out short instead of relying on later cancellation.
    """
    value = sp.Matrix(value)
    symbols = symbol_matrix(spec.name, value.rows, value.cols, spec.symmetric)
    symbols = sp.Matrix(
        value.rows,
        value.cols,
        lambda j, k: 0 if sp.expand(value[j, k]) == 0 else symbols[j, k],
    )
    return Block(spec.name, symbols, value, spec.description, spec.latex, spec.tag)


def expand_blocks(expr, blocks: Sequence[Block]):
    """Substitute blocks back into ``expr``, latest first."""
    for blk in reversed(list(blocks)):
        expr = expr.xreplace(dict(blk.pairs()))
    return expr


def same(a: sp.Matrix, b: sp.Matrix) -> bool:
    """Exact symbolic equality of two matrices of rational functions
    (:func:`derive.zero.all_zero`: cancel's verdict, without its gcds)."""
    return all_zero(sp.Matrix(a - b))


def recognise(value: sp.Matrix, structured: sp.Matrix, blocks: Sequence[Block]) -> sp.Matrix:
    """Return ``structured`` after checking it equals ``value`` once ``blocks``
    are expanded: a derived quantity re-expressed through named intermediates."""
    if not same(expand_blocks(value, blocks), expand_blocks(structured, blocks)):
        raise AssertionError("structured form does not equal the derived value")
    return structured


@dataclass(frozen=True)
class Step:
    """One block-elimination step: solve ``residuals[residual]`` for ``unknown``.

    ``matrix``/``rhs`` name the coefficient matrix and right-hand side of the
    3x3 system when it is not a multiple of the identity (the right-hand side
    is only named when it no longer depends on unsolved unknowns).
    """

    unknown: sp.Matrix
    residual: int
    matrix: BlockSpec | None = None
    rhs: BlockSpec | None = None


@dataclass
class Elimination:
    """Result of :func:`block_eliminate`: explicit solutions and new blocks."""

    solutions: dict[sp.Symbol, sp.Expr]
    blocks: list[Block]
    #: (unknown, value) per step, each value in terms of unknowns solved later;
    #: in reverse order they form a compact chain of definitions.
    partial: list[tuple[sp.Matrix, sp.Matrix]]

    def solve(self, unknown: sp.Matrix) -> sp.Matrix:
        return unknown.xreplace(self.solutions)


def block_eliminate(
    residuals: Sequence[sp.Matrix],
    steps: Sequence[Step],
    context: Sequence[Block] = (),
    identify: dict[str, sp.Matrix] | None = None,
) -> Elimination:
    """Block Gaussian elimination of linear vector equations.

    ``residuals[k] == 0`` are linear in the unknown vectors.  Each step solves
    one residual for one unknown, in terms of the unknowns not yet solved, and
    substitutes into the others.  A scalar-times-identity system is a division;
    any other 3x3 system is solved by explicit cofactors of a named symbolic
    matrix.  ``identify`` may give a structured form (in terms of ``context``
    blocks) for a named matrix or right-hand side; it is checked symbolically
    against what the elimination produced and, if equal, used in its place so
    that the closed form reads physically.  Back-substitution finally makes
    every unknown explicit.
    """
    identify = identify or {}
    res = [sp.Matrix(r) for r in residuals]
    partial: list[tuple[sp.Matrix, sp.Matrix]] = []
    blocks: list[Block] = []

    def named(spec: BlockSpec, value: sp.Matrix) -> Block:
        chosen = identify.get(spec.name, value)
        known = [*context, *blocks]
        if not same(expand_blocks(chosen, known), expand_blocks(value, known)):
            raise AssertionError(f"identification of {spec.name} does not match the elimination")
        blk = make_block(spec, chosen)
        blocks.append(blk)
        return blk

    for n, step in enumerate(steps):
        later = {s for st in steps[n + 1 :] for s in st.unknown.free_symbols}
        A, b = linear_parts(res[step.residual], step.unknown)
        if is_scalar_identity(A):
            x = b / sp.factor(A[0, 0])
        else:
            if step.matrix is None:
                raise ValueError("a non-scalar 3x3 step needs a named matrix block")
            Ab = named(step.matrix, A)
            det_spec = BlockSpec(
                f"det_{step.matrix.name}",
                f"determinant of {step.matrix.name}",
                rf"\det {step.matrix.latex}" if step.matrix.latex else "",
            )
            det_blk = make_block(det_spec, sp.Matrix([det3(Ab.symbols)]))
            blocks.append(det_blk)
            if b.free_symbols & later:
                # The right-hand side still holds unsolved unknowns: name the
                # inverse, so that later steps see a compact linear map.
                inv = make_block(
                    BlockSpec(
                        f"{step.matrix.name}_inv",
                        f"inverse of {step.matrix.name}",
                        rf"{step.matrix.latex}^{{-1}}" if step.matrix.latex else "",
                        symmetric=step.matrix.symmetric,
                    ),
                    cofactor_solve(Ab.symbols, sp.eye(3), det_blk.symbols[0]),
                )
                blocks.append(inv)
                x = inv.symbols * b
            else:
                if step.rhs is not None:
                    b = named(step.rhs, b).symbols
                x = cofactor_solve(Ab.symbols, b, det_blk.symbols[0])
        sub = dict(zip(step.unknown, x, strict=True))
        res = [r.xreplace(sub) for r in res]
        partial.append((step.unknown, x))
    solved: dict[sp.Symbol, sp.Expr] = {}
    for unknown, x in reversed(partial):
        solved.update(zip(unknown, x.xreplace(solved), strict=True))
    return Elimination(solved, blocks, partial)


# --------------------------------------------------------------------------
# Numerically stable arrangements (emitted for CasADi only)


def ldl_solve(
    name: str,
    A: sp.Matrix,
    B: sp.Matrix,
    description: str,
    target: sp.Matrix | None = None,
    refine: bool = True,
) -> tuple[list[Block], sp.Matrix]:
    """Blocks solving ``A X = B`` for a symmetric positive-definite ``A`` by a
    closed-form LDL^T factorisation and substitution, refined once, and the
    symbols of X.

    Why: the adjugate/determinant (Cramer) solution loses digits in proportion
    to the square of A's condition number, and an explicit inverse times a
    matrix is not backward stable either; LDL^T without pivoting is backward
    stable for SPD matrices (Higham, Accuracy and Stability, Thm. 10.3), but
    only normwise: at principal-moment conditions 1e4-1e6 some outputs of the
    latch missed 30x the error of LAPACK's pivoted LU, by up to 3x, in a
    seeded sweep (tests/test_accuracy.py's bar).  One step of
    fixed-precision iterative refinement -- the residual ``B - A X0`` against
    the un-factored A, solved with the same factors, added to X0 -- makes the
    solve componentwise backward stable (Skeel 1980; Higham Thm. 12.3), which
    brings its error to LAPACK's level.  ``A`` is usually the symbols of a named
    matrix (so the factorisation is a handful of scalar operations on them);
    ``target`` gives X's symbols (default fresh ``name_jk``); ``refine=False``
    leaves the refinement out (where the unrefined solve meets the bar).

    Proof (:func:`_prove_ldl`, each identity exact): L D Lᵀ = A, L Y = B and
    D Lᵀ X0 = Y, hence A X0 = B; X0 is then ``A^-1 B`` for every invertible A,
    i.e. equal to the paper's cofactor solution.  The refinement is proven
    the same way (L Y' = ρ, D Lᵀ ΔX = Y', so A ΔX = ρ) with ρ = B - A X0,
    which is 0 because A X0 = B; so ΔX = 0 and X = X0 + ΔX = X0, exactly.
    In floating point ρ is the rounding error of X0 and ΔX its correction.
    """
    n, k = A.rows, B.cols
    L: dict[tuple[int, int], sp.Expr] = {}  # multipliers, t * (1/d)
    t: dict[tuple[int, int], sp.Expr] = {}  # their numerators, L_rj d_j
    d: dict[int, sp.Expr] = {}
    inv: dict[int, sp.Expr] = {}  # 1/d_j: one division per pivot, not per use
    blocks: list[Block] = []

    def sym(label: str) -> sp.Symbol:
        return sp.Symbol(f"{name}_{label}", real=True)

    def add(label: str, syms: list[sp.Symbol], vals: list[sp.Expr], what: str) -> None:
        blocks.append(
            Block(
                f"ldl_{name}_{label}", sp.Matrix(syms), sp.Matrix(vals), f"{what} of {description}"
            )
        )

    for j in range(n):
        rows = list(range(j + 1, n))
        if j:
            vals = [
                A[r, j] - sum((L[r, c] * t[j, c] for c in range(j)), sp.Integer(0)) for r in rows
            ]
            syms = [sym(f"t{r + 1}{j + 1}") for r in rows]
            t.update({(r, j): s_ for r, s_ in zip(rows, syms, strict=True)})
            if rows:
                add(f"t{j + 1}", syms, vals, f"LDL^T numerators, column {j + 1}")
        else:
            t.update({(r, 0): A[r, 0] for r in rows})
        d[j], inv[j] = sym(f"d{j + 1}"), sym(f"r{j + 1}")
        dj = A[j, j] - sum((L[j, c] * t[j, c] for c in range(j)), sp.Integer(0))
        add(f"d{j + 1}", [d[j]], [dj], f"LDL^T pivot {j + 1}")
        add(f"r{j + 1}", [inv[j]], [1 / d[j]], f"reciprocal of LDL^T pivot {j + 1}")
        if rows:
            syms = [sym(f"l{r + 1}{j + 1}") for r in rows]
            add(
                f"l{j + 1}",
                syms,
                [t[r, j] * inv[j] for r in rows],
                f"LDL^T multipliers, column {j + 1}",
            )
            L.update({(r, j): s_ for r, s_ in zip(rows, syms, strict=True)})
    if target is None:
        target = symbol_matrix(name, n, k)
    factors = (L, t, d, inv)

    def substitute(rhs: sp.Matrix, tag: str, out: sp.Matrix, what: str) -> None:
        """Forward substitution L Y = rhs, then out = L^-T D^-1 Y, proven."""
        Y = sp.zeros(n, k)
        for r in range(n):
            for c in range(k):
                Y[r, c] = rhs[r, c] - sum((L[r, j] * Y[j, c] for j in range(r)), sp.Integer(0))
        ys = sp.Matrix(
            n, k, lambda r, c: sym(f"{tag}{r + 1}{c + 1}") if k > 1 else sym(f"{tag}{r + 1}")
        )
        ys = sp.Matrix(n, k, lambda r, c: 0 if Y[r, c] == 0 else ys[r, c])
        blocks.append(Block(f"ldl_{name}_{tag}", ys, Y, f"forward substitution for {what}"))
        X = sp.zeros(n, k)
        for r in reversed(range(n)):
            for c in range(k):
                X[r, c] = ys[r, c] * inv[r] - sum(
                    (L[j, r] * X[j, c] for j in range(r + 1, n)), sp.Integer(0)
                )
        blocks.append(Block(f"{name}_{tag}x", out, X, f"solution of {what} by LDL^T"))
        _prove_ldl(A, rhs, *factors, ys, Y, X, out, blocks, name)

    if not refine:
        substitute(B, "y", target, description)
        blocks[-1] = replace(blocks[-1], name=name)
        return blocks, target
    x0 = sp.Matrix(n, k, lambda r, c: sym(f"x0_{r + 1}{c + 1}" if k > 1 else f"x0_{r + 1}"))
    substitute(B, "y", x0, description)
    # The residual against the un-factored system (A, not L D L^T).
    rho = sp.Matrix(n, k, lambda r, c: sym(f"res{r + 1}{c + 1}" if k > 1 else f"res{r + 1}"))
    blocks.append(Block(f"ldl_{name}_res", rho, B - A * x0, f"residual B - A X0 of {description}"))
    dx = sp.Matrix(n, k, lambda r, c: sym(f"dx{r + 1}{c + 1}" if k > 1 else f"dx{r + 1}"))
    substitute(rho, "z", dx, f"the refinement of {description}")
    blocks.append(Block(name, target, x0 + dx, f"solution of {description} by LDL^T, refined once"))
    return blocks, target


def ldl_replacement(
    blocks: Sequence[Block],
    matrix: str,
    rhs: sp.Matrix,
    solution: sp.Matrix,
    target: sp.Matrix,
    A: sp.Matrix | None = None,
) -> list[Block]:
    """LDL^T blocks that give ``target`` the value of the paper's ``solution`` of
    ``A x = rhs`` (A the named symmetric block ``matrix``).

    ``solution`` is the paper's arrangement (cofactors over ``det_<matrix>``,
    ``adj_<matrix>`` or ``<matrix>_inv``; ``A`` gives the matrix when it is not a block);
    it is checked to solve ``A x = rhs`` (determinant expanded), and
    :func:`ldl_solve` proves the same of ``target``: both are ``A^-1 rhs``.
    """
    if A is None:
        A = next(b for b in blocks if b.name == matrix).symbols
    dets = [b for b in blocks if b.name in (f"adj_{matrix}", f"det_{matrix}", f"{matrix}_inv")]
    gap = A * expand_blocks(solution, dets) - rhs
    if not all_zero(gap):
        raise AssertionError(f"the paper's solution does not solve the {matrix} system")
    new, _ = ldl_solve(str(target[0]).rsplit("_", 1)[0], A, rhs, f"{matrix} x = b", target)
    return new


def _prove_ldl(A, B, L, t, d, inv, ys, Y, X, target, blocks, name) -> None:
    """The three identities behind :func:`ldl_solve`, each checked exactly on
    the symbols of the factors (one level of definitions substituted), so the
    proof stays small for any size: L D Lᵀ = A, L Y = B, D Lᵀ X = Y."""
    n, k = A.rows, B.cols
    value = {s_: v for blk in blocks for s_, v in blk.pairs()}
    recip = {inv[j]: 1 / d[j] for j in range(n)}

    def lower_unit(r: int, c: int) -> sp.Expr:  # L with its unit diagonal
        return sp.Integer(1) if r == c else L.get((r, c), sp.Integer(0))

    def zero(e: sp.Expr) -> bool:
        return all_zero([e])

    def lval(r: int, c: int) -> sp.Expr:  # L_rc = t_rc / d_c
        return value[L[r, c]].xreplace(recip)

    for r in range(n):
        for j in range(r + 1):
            # (L D L^T)_rj with one factor L_jc written as t_jc / d_c, and the
            # last term through the definitions of t_rj (or d_j) from A_rj.
            lower = sum((lower_unit(r, c) * lval(j, c) * d[c] for c in range(j)), sp.Integer(0))
            if r == j:
                last = value[d[j]]
            else:
                num = lval(r, j) * d[j]
                last = num.xreplace({num_s: value.get(num_s, num_s) for num_s in num.free_symbols})
            if not zero(lower + last - A[r, j]):
                raise AssertionError(f"{name}: L D L^T != A at ({r + 1}, {j + 1})")
    T = sp.Matrix(
        n,
        k,
        lambda r, c: (
            ys[r, c] * inv[r]
            - sum((lower_unit(j, r) * target[j, c] for j in range(r + 1, n)), sp.Integer(0))
        ),
    )
    ymap = {ys[r, c]: Y[r, c] for r in range(n) for c in range(k) if ys[r, c] != 0}
    for r in range(n):
        for c in range(k):
            earlier = sum((lower_unit(r, j) * ys[j, c] for j in range(r)), sp.Integer(0))
            ysym = B[r, c] - earlier  # row r of L Y = B, solved for Y_r
            if not zero(ysym.xreplace(ymap) - Y[r, c]):
                raise AssertionError(f"{name}: emitted Y is not the forward substitution")
            if not zero(ysym + earlier - B[r, c]) or (ys[r, c] == 0 and not zero(Y[r, c])):
                raise AssertionError(f"{name}: L Y != B")
            tail = sum((lower_unit(j, r) * target[j, c] for j in range(r + 1, n)), sp.Integer(0))
            back = d[r] * (T[r, c] + tail).xreplace(recip)
            if not zero(back - ys[r, c]):
                raise AssertionError(f"{name}: D L^T X != Y")
    # The emitted X is T with the later rows substituted (back substitution).
    done: dict[sp.Symbol, sp.Expr] = {}
    for r in reversed(range(n)):
        for c in range(k):
            if not zero(T[r, c].xreplace(done) - X[r, c]):
                raise AssertionError(f"{name}: emitted X is not the back substitution")
        done.update({target[r, c]: X[r, c] for c in range(k)})
